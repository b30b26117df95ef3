kind: train
mrpm_version: 0.1.0
git_sha: 7ce6895dfa237cdc0e1ab40ff08bb96eeeb76436-dirty
created: '2026-12-16T23:04:24+00:00'
