kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: 89ca21bfb4a13ca780998d6b05d08228ff556027
created: '2026-12-22T02:05:40+00:00'
