kind: train
mrpm_version: 0.1.0
git_sha: 3d6d4e568648a60abcfce0d67c8f2a257a867b12-dirty
created: '2026-12-21T20:11:54+00:00'
