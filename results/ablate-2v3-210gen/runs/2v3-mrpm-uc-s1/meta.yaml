kind: train
mrpm_version: 0.1.0
git_sha: c8d8c51d8a601f409dc724a0b514e4a1b0541a63
created: '2026-12-19T21:52:20+00:00'
