kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: unknown
created: '2026-12-13T21:39:25+00:00'
