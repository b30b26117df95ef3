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
  actor_width: 128
  critic_width: 128
  rel_pos_scale: 30.0
  sort_intruders: true
  polar_inputs: true
  ego_frame: true
  velocity_commands: true
  intercept_inputs: true
  encoder: entity
  embed_width: 32
  mate_times: true
  layer_norm: false
  action: plan
  decision_every: 1
  plan_modes: lookahead
maddpg:
  gamma: 0.95
  lr_actor: 0.02
  lr_critic: 0.02
  buffer_size: 500000
  batch_size: 256
  tau: 0.01
  noise_std: 0.1
  grad_clip: 0.5
  action_reg: 0.001
  updates_per_generation: 50
  episodes_per_generation: 1
  warmup: 1000
  n_step: 1
  twin_critics: false
  target_noise: 0.0
  policy_delay: 1
  noise_std_min: -1.0
  critic_atoms: 1
  v_min: -100.0
  v_max: 100.0
de:
  population: 10
  f_s: 0.48
  c_r: 0.25
ppo:
  episodes: 256
  gamma: 0.99
  gae_lambda: 0.95
  lr: 0.001
  anneal_lr: false
  epochs: 3
  minibatch: 4096
  clip: 0.2
  value_clip: 0.0
  value_coef: 0.5
  entropy_coef: 0.0
  grad_clip: 0.5
  target_kl: 0.0
  init_log_std: 0.0
  share_actor: true
  value_norm: true
  init_from: ''
  init_minutes: 0.0
  reward: variant
  critic_warmup: 0
  bc_coef: 0.0
  bc_decay: 1.0
dagger:
  episodes: 1024
  teacher: lookahead
  label_every: 20
  beta: 0.5
  beta_decay: 0.5
  dataset: 400000
  updates: 400
  batch_size: 1024
  lr: 0.001
train:
  method: dagger
  generations: 100000
  max_env_steps: 0
  max_minutes: 120.0
  compile: false
  equal_episodes: true
  episodes_per_team: 8
  sync_every: 1
  test_every: 2
  test_episodes: 200
  checkpoint_every: 1
  keep_checkpoints: 2
  seed: 0
  curriculum: []
eval:
  episodes: 100000
  batch_size: 8192
  seed: 0
scripted:
  settings: ''
  replan_every: 0
