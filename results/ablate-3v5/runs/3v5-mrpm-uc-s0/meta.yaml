kind: train
mrpm_version: 0.1.0
git_sha: f77de7a5c63346bde56a94d5cb6a28fbe5934d31
created: '2026-12-15T16:16:37+00:00'
