command: compare
cases:
- 2v3
- 3v5
rows:
- mrpm
- mrpm-we
- maddpg
- de
- mappo
- ippo
- assign
- greedy
seeds: 3
first_seed: 0
preset: null
overrides: []
episodes: null
eval_seed: 0
executor: local
