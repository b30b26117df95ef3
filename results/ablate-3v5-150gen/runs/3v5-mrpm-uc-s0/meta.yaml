kind: train
mrpm_version: 0.1.0
git_sha: d56b3c7fe5a4ea9c465d12a65173c11247d9a2f6
created: '2026-12-19T22:39:07+00:00'
