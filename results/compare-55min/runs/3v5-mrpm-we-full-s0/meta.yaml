kind: train
mrpm_version: 0.1.0
git_sha: d26709079452871551a7b58d62a838ff2bb30965-dirty
created: '2026-12-17T08:28:21+00:00'
