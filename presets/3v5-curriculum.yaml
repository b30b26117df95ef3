# 3v5 by a curriculum over team sizes (issue 42; docs/learners.md, "A curriculum over team
# sizes"): presets/3v5-entity.yaml (the entity encoder, whose networks fit every case, with
# the 2v3 inputs), trained 1v1 -> 1v2 -> 2v3 -> 3v5 in one run of train.max_minutes. Each
# stage plays this scene and these rewards at its own team sizes (those of presets/2v3.yaml
# and presets/3v5.yaml, which differ only in team sizes) and moves on at the first test
# whose SR reaches success_rate, or after max_env_steps env steps in the stage.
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
  encoder: entity       # not in the paper: an encoder over intruder and defender tokens, the
                        # same networks for any team sizes (docs/learners.md)
  layers: 3             # the paper: 5 (the head's dense layers here)
  actor_width: 64       # not in the paper (Table 3 is missing)
  critic_width: 128
  layer_norm: false
  rel_pos_scale: 30.0   # not in the paper: relative positions enter the networks in units of
                        # b_c/30 (the observation is unchanged); 1v1 learned 3-5x faster (docs/learners.md)
  sort_intruders: true  # not in the paper: intruder inputs nearest first, and each agent's distance
  polar_inputs: true    # and direction appended; without them an actor cannot even imitate greedy
  ego_frame: true       # not in the paper: inputs and actor commands in each defender's frame toward
                        # its nearest intruder; MADDPG then keeps an aim (docs/learners.md)
  velocity_commands: false  # the 2v3 preset's acceleration commands
  intercept_inputs: true  # the 2v3 preset's: per intruder, each defender's predicted intercept
                        # time and its arrival time (docs/journal.md)
maddpg:
  gamma: 0.95
  lr_actor: 0.001       # the paper: 0.02
  lr_critic: 0.001
  buffer_size: 500000
  batch_size: 1024      # the paper: 256
  tau: 0.05             # not in the paper; fewer, larger updates track faster
  noise_std: 0.4        # not in the paper: each x_PG episode draws its noise std in
  noise_std_min: 0.05   # [noise_std_min, noise_std] (FastTD3's mixed noise)
  updates_per_generation: 150
  episodes_per_generation: 64  # x_PG's parallel exploration episodes per generation
  warmup: 10000
  n_step: 5             # the 2v3 preset's 5-step TD targets (docs/journal.md)
ppo:                    # MAPPO and IPPO (not in the paper; docs/learners.md), at MRPM's budget
  episodes: 256         # whole episodes per iteration: more iterations per minute beat larger
                        # batches on 2v3 (256 against 1024, 8-minute runs, docs/journal.md)
  gamma: 0.99
  gae_lambda: 0.95
  lr: 0.001             # 0.003: no better in an 8-minute 2v3 run; with init_log_std -1 it diverged
  anneal_lr: false      # the budget is max_minutes
  epochs: 3
  minibatch: 4096
  clip: 0.2
  value_clip: 0.0
  value_coef: 0.5
  entropy_coef: 0.0
  grad_clip: 0.5
  target_kl: 0.0
  init_log_std: 0.0
  share_actor: true     # one actor with a one-hot slot index
  value_norm: true
de:
  population: 10
  f_s: 0.48
  c_r: 0.25
train:
  generations: 100000   # the paper: 3.5 million; the budget here is max_minutes
  max_minutes: 120.0    # every stage included (issue 42's budget)
  episodes_per_team: 8  # the paper: 1; each DE comparison is over 8 shared episodes
  seed: 0
  curriculum:           # not in the paper; caps in env steps, so a resumed run moves on alike
    - {case: 1v1, success_rate: 0.9, max_env_steps: 500000}
    - {case: 1v2, success_rate: 0.85, max_env_steps: 1000000}
    - {case: 2v3, success_rate: 0.75, max_env_steps: 2500000}
    - {case: 3v5}
eval:
  episodes: 100000
  batch_size: 8192      # episodes per evaluation batch: fastest of 2048-16384 here (docs/experiments.md)
  seed: 0
