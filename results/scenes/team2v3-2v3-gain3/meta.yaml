kind: evaluate-run
mrpm_version: 0.1.0
git_sha: 8eea7c4eefe48a3bfe70512cc1ec3244bbc4234b
created: '2026-12-22T02:01:36+00:00'
