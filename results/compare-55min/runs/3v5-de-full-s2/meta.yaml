kind: train
mrpm_version: 0.1.0
git_sha: 7be9b0aa5809e0037d907806c5ed63e9438b285b
created: '2026-12-17T12:47:25+00:00'
