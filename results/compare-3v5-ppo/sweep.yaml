command: compare
cases:
- 3v5
rows:
- mrpm
- mappo
- ippo
seeds: 1
first_seed: 0
preset: null
overrides: []
episodes: 100000
eval_seed: 0
executor: local
