command: compare
cases:
- 3v5
rows:
- mrpm
- mrpm-we
- maddpg
- assign
seeds: 3
first_seed: 0
preset: 3v5-curriculum
overrides:
- train.checkpoint_every=5
episodes: null
eval_seed: 0
executor: local
