kind: train
mrpm_version: 0.1.0
git_sha: e5760579c82ee3c5867171a7fc331c0748f15493
created: '2026-12-21T19:21:23+00:00'
