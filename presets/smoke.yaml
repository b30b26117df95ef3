# Tiny settings for tests and quick checks: the 2v3 scene with a budget of seconds.
scene:
  n_def: 2
  n_int: 3
net:
  layers: 3
  actor_width: 16
  critic_width: 16
maddpg:
  lr_actor: 0.001
  lr_critic: 0.001
  buffer_size: 20000
  batch_size: 64
  updates_per_generation: 10
  warmup: 200
de:
  population: 4
ppo:
  episodes: 8
  minibatch: 256
  epochs: 2
train:
  generations: 4
  episodes_per_team: 1
  test_every: 2
  test_episodes: 16
  checkpoint_every: 2
eval:
  episodes: 256
  batch_size: 256
