kind: train
mrpm_version: 0.1.0
git_sha: 27a9cc7a99f172316b0f246372bb1262cf16e65b-dirty
created: '2026-12-17T11:45:28+00:00'
