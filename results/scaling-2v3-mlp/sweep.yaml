command: compare
cases:
- 2v3
rows:
- mrpm
seeds: 1
first_seed: 0
preset: null
overrides:
- net.encoder=mlp
episodes: 100000
eval_seed: 0
executor: local
