command: ablate
cases:
- 3v5
rows:
- u
- ur
- uc
seeds: 3
first_seed: 0
preset: null
overrides:
- train.generations=150
- train.max_minutes=0
episodes: null
eval_seed: 0
executor: local
