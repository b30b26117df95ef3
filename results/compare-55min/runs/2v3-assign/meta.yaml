kind: evaluate-baseline
mrpm_version: 0.1.0
git_sha: 3edd325b0c506094013e463588e2a605bcbebd17
created: '2026-12-16T08:50:58+00:00'
