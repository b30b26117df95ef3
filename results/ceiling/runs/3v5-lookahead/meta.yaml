kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: 22d6164012d73cc75cbc5ad24b730312630e8a40
created: '2026-12-21T14:19:51+00:00'
