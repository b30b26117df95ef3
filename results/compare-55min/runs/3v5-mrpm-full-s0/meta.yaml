kind: train
mrpm_version: 0.1.0
git_sha: a00ac4fb6de19612812ff09e5faf3ea17292a7f2-dirty
created: '2026-12-17T08:26:53+00:00'
