command: compare
cases:
- 2v3
- 3v5
rows:
- lookahead
seeds: 1
first_seed: 0
preset: null
overrides: []
episodes: null
eval_seed: 0
executor: local
