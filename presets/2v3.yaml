# Case 1 of the paper: 2 defenders against 3 intruders. Scene and rewards as SPEC.md but for
# the interception value (sv_intercept, below). Learner values: a laptop budget (under an
# hour on a 2-core machine), chosen in the trials of docs/learners.md. At this budget MRPM
# beats greedy on 2v3 (SR 65 %, three seeds) but not assign (92 %) (docs/learners.md,
# Status). The committed 2v3 sweeps (results/) ran before intercept_inputs (commit 1f164a7),
# but for compare-2v3-intercept and compare-2v3-four-s0.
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
  evasion_gain: 2.0     # g = a_max of the intruders (SPEC §1; the paper's literal g is 1)
  random_accel_std: 2.0 # not in the paper
reward:
  variant: full
  k_alpha: 0.5          # not in the paper (SPEC §2 left it open). At 2 an interception lowers
                        # r_usu (i~ switches to a farther intruder); at 0.5 it raises it (docs/learners.md)
  sv_arrive_nearest: -1.0
  sv_arrive_other: -1.0
  sv_intercept: 10.0    # the paper: +2 T_e. With several intruders +2 T_e was too weak to learn
                        # interceptions at this budget; +10 T_e learned 1v2 and 2v3 (docs/learners.md)
  sv_damaged: -2.0
  sv_end: 5.0           # sign of (d) as SPEC §2 (the paper's print swaps it)
net:
  layers: 3             # the paper: 5; 3 runs 1.3x more generations per minute and learned
                        # no worse in 10-minute trials (docs/learners.md)
  actor_width: 64       # not in the paper (Table 3 is missing)
  critic_width: 64
  rel_pos_scale: 30.0   # not in the paper: relative positions enter the networks in units of
                        # b_c/30 (the observation is unchanged); 1v1 learned 3-5x faster (docs/learners.md)
  sort_intruders: true  # not in the paper: intruder inputs nearest first, and each agent's distance
  polar_inputs: true    # and direction appended; without them an actor cannot even imitate greedy
  ego_frame: true       # not in the paper: inputs and actor commands in each defender's frame toward
                        # its nearest intruder; MADDPG then keeps an aim (docs/learners.md, The ego frame)
  velocity_commands: false  # true: the ego command is a desired velocity (velocity control); on 2v3
                        # it learned faster for 100 generations, then stalled lower (docs/learners.md)
  intercept_inputs: true  # not in the paper: per intruder, each defender's predicted intercept time
                        # and its arrival time; SR 56 -> 65 %, three seeds (docs/learners.md, Intercept-time inputs)
maddpg:
  gamma: 0.95
  lr_actor: 0.001       # the paper: 0.02
  lr_critic: 0.001
  buffer_size: 200000
  batch_size: 256
  tau: 0.01             # not in the paper
  noise_std: 0.3        # not in the paper
  updates_per_generation: 400  # updates, not episodes, limit learning here (docs/learners.md)
  episodes_per_generation: 4
  warmup: 2000
  n_step: 5             # not in the paper (one-step targets): 5-step TD targets doubled the
                        # 2v3 test SR at this budget (docs/learners.md, Longer credit)
de:
  population: 10
  f_s: 0.48
  c_r: 0.25
train:
  generations: 300      # the paper: 3.5 million; about 31 minutes here (9.8 per minute, benchmarks/train.py)
  episodes_per_team: 1
  seed: 0
eval:
  episodes: 100000
  batch_size: 8192      # episodes per evaluation batch: fastest of 2048-16384 here (docs/experiments.md)
  seed: 0
