kind: train
mrpm_version: 0.1.0
git_sha: 1255771e6dd28f26477d45b149e236768a4415dc
created: '2026-12-22T01:01:47+00:00'
