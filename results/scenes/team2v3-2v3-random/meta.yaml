kind: evaluate-run
mrpm_version: 0.1.0
git_sha: 78b924fffca5e01051da11c3ec8421927352c669
created: '2026-12-22T01:10:14+00:00'
