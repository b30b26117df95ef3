kind: train
mrpm_version: 0.1.0
git_sha: 245fd1c352bf6c883a95b33e2e1ab3d262276ca4
created: '2026-12-15T21:35:53+00:00'
