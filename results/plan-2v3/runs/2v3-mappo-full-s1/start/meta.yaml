kind: train
mrpm_version: 0.1.0
git_sha: e3bb07314a7c9f8e5852c0fa88fab85e96fe0f18
created: '2026-12-21T21:07:59+00:00'
