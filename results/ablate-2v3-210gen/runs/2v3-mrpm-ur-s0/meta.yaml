kind: train
mrpm_version: 0.1.0
git_sha: 5f5ac47d34f31742883637f5f1ef04e5f84af8c1
created: '2026-12-19T19:45:39+00:00'
