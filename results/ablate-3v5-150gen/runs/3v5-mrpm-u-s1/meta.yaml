kind: train
mrpm_version: 0.1.0
git_sha: 0999768d9a840f7e410e193d7f14f2bd0511c682
created: '2026-12-19T23:14:23+00:00'
