kind: train
mrpm_version: 0.1.0
git_sha: d24be029be674ee4da2938ce697e768b05bcca0f
created: '2026-12-19T23:00:12+00:00'
