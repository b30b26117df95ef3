kind: train
mrpm_version: 0.1.0
git_sha: af437da9f3bd2d560cfe7337fb50b2c68a8bd03d
created: '2026-12-21T22:05:25+00:00'
