kind: train
mrpm_version: 0.1.0
git_sha: ef6a7a2d388dd56363c00d76454a75b0f9d56123
created: '2026-12-22T00:36:31+00:00'
