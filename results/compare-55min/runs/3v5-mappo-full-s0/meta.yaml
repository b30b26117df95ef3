kind: train
mrpm_version: 0.1.0
git_sha: 3d9cd6f6bbf78cf1ad0300de9b337e7095f35820
created: '2026-12-16T18:48:33+00:00'
