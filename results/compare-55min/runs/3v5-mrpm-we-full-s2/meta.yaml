kind: train
mrpm_version: 0.1.0
git_sha: d26709079452871551a7b58d62a838ff2bb30965-dirty
created: '2026-12-17T09:30:27+00:00'
