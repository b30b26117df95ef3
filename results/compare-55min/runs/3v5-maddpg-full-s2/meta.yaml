kind: train
mrpm_version: 0.1.0
git_sha: efdb997e42c65a1f4d389846e096df4fd51443ce-dirty
created: '2026-12-17T10:33:45+00:00'
