kind: train
mrpm_version: 0.1.0
git_sha: e436a8cf9362832392358e6e4f997d2b57d0bd02
created: '2026-12-17T06:17:15+00:00'
