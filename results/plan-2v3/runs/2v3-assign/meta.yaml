kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: 56ce9f798d61e56d933b0bf3124693ac6104bf6d
created: '2026-12-21T22:37:35+00:00'
