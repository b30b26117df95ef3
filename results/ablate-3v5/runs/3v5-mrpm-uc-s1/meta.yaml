kind: train
mrpm_version: 0.1.0
git_sha: 0eaaf78ed4689a3bb1e724e55804abb74ef864d7
created: '2026-12-15T18:33:06+00:00'
