kind: train
mrpm_version: 0.1.0
git_sha: f67a80d7bf69bfac8ac1abb5f58e36523d4e557e
created: '2026-12-21T16:10:24+00:00'
