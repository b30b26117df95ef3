kind: train
mrpm_version: 0.1.0
git_sha: 93976e18a5ff3b727b3cabac4042349127112f1f-dirty
created: '2026-12-21T18:46:30+00:00'
