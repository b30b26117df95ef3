scene:
  n_def: 3
  n_int: 5
  arena: 200.0
  center:
  - 100.0
  - 100.0
  region_radius: 12.0
  horizon: 30.0
  dt: 0.1
  def_a_max: 4.0
  def_v_max: 12.0
  int_a_max: 2.0
  int_v_max: 6.0
  d_col: 2.0
  d_nei: 15.0
  def_spawn:
  - 0.0
  - 0.3
  int_spawn:
  - 0.8
  - 1.0
  intruders: proposed
  k_rho: 1.0
  k_v: 3.0
  evasion_gain: 2.0
  random_accel_std: 2.0
reward:
  variant: full
  k_alpha: 0.5
  sv_arrive_nearest: -1.0
  sv_arrive_other: -1.0
  sv_intercept: 10.0
  sv_damaged: -2.0
  sv_end: 5.0
net:
  layers: 3
  actor_width: 64
  critic_width: 64
  rel_pos_scale: 30.0
  sort_intruders: true
  polar_inputs: true
  ego_frame: true
  velocity_commands: true
maddpg:
  gamma: 0.95
  lr_actor: 0.001
  lr_critic: 0.001
  buffer_size: 200000
  batch_size: 256
  tau: 0.01
  noise_std: 0.3
  grad_clip: 0.5
  action_reg: 0.001
  updates_per_generation: 400
  episodes_per_generation: 4
  warmup: 2000
  n_step: 1
de:
  population: 10
  f_s: 0.48
  c_r: 0.25
train:
  method: mrpm
  generations: 200
  max_env_steps: 0
  episodes_per_team: 1
  sync_every: 1
  test_every: 10
  test_episodes: 100
  checkpoint_every: 50
  keep_checkpoints: 2
  seed: 0
eval:
  episodes: 100000
  batch_size: 8192
  seed: 0
