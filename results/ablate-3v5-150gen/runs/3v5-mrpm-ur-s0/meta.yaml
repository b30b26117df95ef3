kind: train
mrpm_version: 0.1.0
git_sha: 6a10bef461405872df8b81498586ac9fac84a42b
created: '2026-12-19T22:02:09+00:00'
