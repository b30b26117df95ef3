kind: train
mrpm_version: 0.1.0
git_sha: 0e49b2b96b4d4bd9fb08bd2aecfeae341dec32b2-dirty
created: '2026-12-16T20:42:01+00:00'
