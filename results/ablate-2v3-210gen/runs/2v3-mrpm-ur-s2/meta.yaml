kind: train
mrpm_version: 0.1.0
git_sha: 20e73419854ff45d93641bc3b513d409b51fe817
created: '2026-12-19T20:15:52+00:00'
