kind: train
mrpm_version: 0.1.0
git_sha: 4637f186e5ed1a88f071690f43d5d512fa4b5c31
created: '2026-12-18T20:06:53+00:00'
