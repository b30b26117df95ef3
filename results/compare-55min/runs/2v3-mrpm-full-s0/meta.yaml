kind: train
mrpm_version: 0.1.0
git_sha: 18fb9da356c5d4fdbd825f041a00e0a874e273cd-dirty
created: '2026-12-16T14:34:45+00:00'
