kind: train
mrpm_version: 0.1.0
git_sha: 9eabdc5f82732ce9ce3d8fa5aae3557366d15dde
created: '2026-12-17T03:07:11+00:00'
