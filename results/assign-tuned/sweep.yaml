command: compare
cases:
- 2v3
rows:
- assign
seeds: 1
first_seed: 0
preset: null
overrides: []
episodes: null
eval_seed: 0
executor: local
