kind: train
mrpm_version: 0.1.0
git_sha: 308845d973e11483c773b394bb53e5be97ae19cf
created: '2026-12-21T16:18:56+00:00'
