kind: train
mrpm_version: 0.1.0
git_sha: 6193e46913b4340edaf1c01753142f633f328b8b-dirty
created: '2026-12-21T19:00:28+00:00'
