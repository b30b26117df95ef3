kind: train
mrpm_version: 0.1.0
git_sha: 210487e27b0c1a3b5df868b3b1b8bbd608f7e5eb
created: '2026-12-17T07:16:24+00:00'
