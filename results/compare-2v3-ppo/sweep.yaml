command: compare
cases:
- 2v3
rows:
- mappo
- ippo
- assign
seeds: 1
first_seed: 0
preset: null
overrides: []
episodes: 100000
eval_seed: 0
executor: local
