kind: train
mrpm_version: 0.1.0
git_sha: a808112a8dda321954f86c2bb8473bc31a40ee98
created: '2026-12-19T20:07:29+00:00'
