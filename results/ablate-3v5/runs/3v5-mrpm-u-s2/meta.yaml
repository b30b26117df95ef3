kind: train
mrpm_version: 0.1.0
git_sha: a092090e9b82a1e6779a1c071705db60ad205845
created: '2026-12-15T19:40:57+00:00'
