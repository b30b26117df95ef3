command: compare
cases:
- 2v3
rows:
- mappo
- assign
seeds: 1
first_seed: 1
preset: 2v3-plan-ppo
overrides: []
episodes: null
eval_seed: 0
executor: local
