# Every value the paper gives (Sections "MRPE" and "Parameter settings"), case 1 (2v3).
# Values the paper does not give follow SPEC.md and are marked "not in the paper".
scene:
  n_def: 2
  n_int: 3
  arena: 200.0          # [0, 200]^2
  center: [100.0, 100.0]
  region_radius: 12.0   # d_c
  horizon: 30.0         # T
  dt: 0.1
  def_a_max: 4.0
  def_v_max: 12.0
  int_a_max: 2.0
  int_v_max: 6.0
  d_col: 2.0            # not in the paper (Table 2 is missing): SPEC §1
  d_nei: 15.0           # not in the paper: SPEC §1
  def_spawn: [0.0, 0.3]
  int_spawn: [0.8, 1.0]
  intruders: proposed
  k_rho: 1.0
  k_v: 3.0
  evasion_gain: 1.0     # the paper's literal g = 1 (the other presets use a_max, SPEC §1)
  random_accel_std: 2.0 # not in the paper
reward:
  variant: full
  k_alpha: 2.0          # not in the paper: SPEC §2
  sv_arrive_nearest: -1.0
  sv_arrive_other: -1.0
  sv_intercept: 2.0
  sv_damaged: -2.0
  sv_end: 5.0           # sign of (d) as SPEC §2 (the paper's print swaps it)
net:
  layers: 5
  actor_width: 64       # not in the paper (Table 3 is missing)
  critic_width: 64      # not in the paper
  action: accel         # the paper's actors output accelerations (plan: issue 41, --method dagger)
maddpg:
  gamma: 0.95
  lr_actor: 0.02
  lr_critic: 0.02
  buffer_size: 500000
  batch_size: 256
  tau: 0.01             # not in the paper
  noise_std: 0.1        # not in the paper
de:
  population: 10
  f_s: 0.48
  c_r: 0.25
train:
  generations: 3500000
  episodes_per_team: 1
  seed: 0               # not in the paper
eval:
  episodes: 100000
  batch_size: 8192      # not in the paper: episodes per evaluation batch, fastest of 2048-16384 here
  seed: 0               # not in the paper
