command: ablate
cases:
- 2v3
rows:
- u
- ur
- uc
seeds: 3
first_seed: 0
preset: null
overrides:
- train.generations=210
- train.max_minutes=0
episodes: null
eval_seed: 0
executor: local
