kind: train
mrpm_version: 0.1.0
git_sha: 65609955b2cd92ae9fbc1bb0ef6a030e4f788f79-dirty
created: '2026-12-16T17:19:04+00:00'
