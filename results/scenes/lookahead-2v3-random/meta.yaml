kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: feffe94efff42dbe0dabeefe4730296feabfa8bc
created: '2026-12-22T01:32:56+00:00'
