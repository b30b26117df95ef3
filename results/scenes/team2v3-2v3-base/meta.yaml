kind: evaluate-run
mrpm_version: 0.1.0
git_sha: ef6a7a2d388dd56363c00d76454a75b0f9d56123
created: '2026-12-22T00:44:19+00:00'
