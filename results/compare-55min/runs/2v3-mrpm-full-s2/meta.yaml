kind: train
mrpm_version: 0.1.0
git_sha: 113a50b7ed2f083a85d87d4a94fc543c738163fd-dirty
created: '2026-12-16T23:35:09+00:00'
