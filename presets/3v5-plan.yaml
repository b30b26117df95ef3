# 3v5 with plan-level actions on the entity encoder (issue 41; docs/learners.md): each
# defender scores every intruder's modes (lookahead's controllers) every step; trained by
# DAgger on lookahead's labels of its own states. Scene and rewards: presets/3v5.yaml's.
# Measured so far (seed 0, docs/journal.md): test SR about 80-87 % after 50 minutes on the
# busy 2-core machine, under assign's 93.55 %.
scene:
  n_def: 3
  n_int: 5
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
  encoder: entity         # one network per defender for any team sizes (4v7: docs/results.md)
  embed_width: 32
  layers: 3
  actor_width: 128
  critic_width: 128       # unused by dagger
  rel_pos_scale: 30.0
  sort_intruders: true
  polar_inputs: true
  ego_frame: true
  velocity_commands: true # unused by plan-level actions
  intercept_inputs: true
  action: plan
  plan_modes: lookahead
  decision_every: 1
dagger:
  episodes: 1024         # many episodes, labelled seldom: a label call costs about the same
  label_every: 20         # for 128 states as for 1,024 (docs/options.md)
  teacher: lookahead
  beta: 0.5
  beta_decay: 0.5
  dataset: 400000
  updates: 400
  batch_size: 1024
  lr: 0.001
train:
  method: dagger
  generations: 100000
  max_minutes: 120.0      # the issue's budget: 2 hours of one core, teacher labels included
  episodes_per_team: 8    # unused by dagger (the case preset's value)
  test_every: 2
  test_episodes: 200
  checkpoint_every: 1     # a checkpoint holds the labelled dataset
  seed: 0
eval:
  episodes: 100000
  batch_size: 8192      # episodes per evaluation batch: fastest of 2048-16384 here (docs/experiments.md)
  seed: 0
