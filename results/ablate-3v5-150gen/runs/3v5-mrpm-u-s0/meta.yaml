kind: train
mrpm_version: 0.1.0
git_sha: 2e80daf13ef9e3b76f4caf046ada448949de03ee
created: '2026-12-19T21:04:03+00:00'
