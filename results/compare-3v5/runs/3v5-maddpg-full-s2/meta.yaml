kind: train
mrpm_version: 0.1.0
git_sha: a274b6c07116442151d096454fef164ea8f9f15e
created: '2026-12-15T16:26:34+00:00'
