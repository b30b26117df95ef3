kind: train
mrpm_version: 0.1.0
git_sha: unknown
created: '2026-12-13T21:21:00+00:00'
