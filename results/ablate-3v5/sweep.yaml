command: ablate
cases:
- 3v5
rows:
- u
- ur
- uc
- full
seeds: 3
first_seed: 0
preset: null
overrides: []
episodes: 100000
eval_seed: 0
executor: local
