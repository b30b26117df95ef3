kind: train
mrpm_version: 0.1.0
git_sha: 66457135fc7d754dd87122388eb016a894518d8c-dirty
created: '2026-12-18T19:05:07+00:00'
