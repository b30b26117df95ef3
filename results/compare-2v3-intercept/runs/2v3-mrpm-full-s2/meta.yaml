kind: train
mrpm_version: 0.1.0
git_sha: c08981cdab207871baef856c845d4e8cff7b85d3
created: '2026-12-15T22:36:05+00:00'
