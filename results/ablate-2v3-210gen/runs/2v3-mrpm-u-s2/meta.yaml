kind: train
mrpm_version: 0.1.0
git_sha: b1ebd16b511aa1eeeae76fda6ed19df9276bf6a0
created: '2026-12-19T19:37:30+00:00'
