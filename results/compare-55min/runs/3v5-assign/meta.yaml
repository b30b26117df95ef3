kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: b580c38d6b089a7111b76d20a454368955391393
created: '2026-12-15T14:56:03+00:00'
