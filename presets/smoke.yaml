# Tiny settings for tests and quick checks: the 2v3 scene with a minute budget.
scene:
  n_def: 2
  n_int: 3
net:
  layers: 3
  actor_width: 16
  critic_width: 16
maddpg:
  buffer_size: 20000
  batch_size: 64
de:
  population: 4
train:
  generations: 4
  episodes_per_team: 1
eval:
  episodes: 256
  batch_size: 256
