kind: train
mrpm_version: 0.1.0
git_sha: ef28c7b08ad290171f2b36d4357a18519b41afba
created: '2026-12-17T04:06:13+00:00'
