kind: train
mrpm_version: 0.1.0
git_sha: fc60a3e82aff18b066b15d58c8b380f2dc68cea5
created: '2026-12-21T17:25:16+00:00'
