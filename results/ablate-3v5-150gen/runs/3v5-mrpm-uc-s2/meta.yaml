kind: train
mrpm_version: 0.1.0
git_sha: 4624c0891c06ddf875c869a385d8686b80247486
created: '2026-12-20T00:49:50+00:00'
