# An easy scene for quick learning checks (tests/test_learning.py): one defender, one
# intruder that flies straight at the region (no evasion), spawning closer, and a larger
# collision distance. Not the paper's scene.
scene:
  n_def: 1
  n_int: 1
  d_col: 6.0
  int_spawn: [0.5, 0.6]
  evasion_gain: 0.0
net:
  layers: 3
  actor_width: 32
  critic_width: 32
maddpg:
  lr_actor: 0.001
  lr_critic: 0.001
  buffer_size: 200000
  noise_std: 0.3
  updates_per_generation: 100
  episodes_per_generation: 4
  warmup: 1000
de:
  population: 10
train:
  generations: 40
  test_every: 40
  test_episodes: 200
