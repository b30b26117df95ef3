kind: train
mrpm_version: 0.1.0
git_sha: eb7503bbef5b781a25b613134032edf360a46f2d-dirty
created: '2026-12-19T19:13:33+00:00'
