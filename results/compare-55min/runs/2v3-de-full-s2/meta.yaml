kind: train
mrpm_version: 0.1.0
git_sha: d7f7ad71d7b108c864745ef940da45e7a3d57be6
created: '2026-12-17T05:18:29+00:00'
