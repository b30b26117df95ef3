kind: train
mrpm_version: 0.1.0
git_sha: 3e8f8a88db98c2802c08b2d202089e2d829aaf6d
created: '2026-12-19T22:22:53+00:00'
