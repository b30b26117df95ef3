kind: train
mrpm_version: 0.1.0
git_sha: 3d58dfe8eb53d8ec2efeef99add97c3a3d8be75a
created: '2026-12-14T02:01:25+00:00'
