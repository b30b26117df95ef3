kind: evaluate-run
mrpm_version: 0.1.0
git_sha: b6287a9dd24e8adc3d8a1125a87ed65d6454bd12-dirty
created: '2026-12-16T23:20:56+00:00'
