# 2v3, plan-level actions, RL after DAgger (issue 41, design 2; docs/learners.md): the
# 2v3-plan DAgger run first (33 minutes, into RUN/start/, with this run's seed), then PPO on
# its team, 120 minutes in all (the first runs had 75, their test SR still rising):
#   mrpm train --preset 2v3-plan-ppo --out runs/2v3-plan-ppo-s0
# MAPPO on SR itself (ppo.reward success), critics warmed up 8 iterations with the actors
# frozen, then a constant behaviour-cloning weight toward the start. Measured (seed 0, its
# DAgger start trained apart, results/plan-trials/): 94.71 % held-out over 10^5 episodes
# after 33 + 42 minutes on the busy 2-core machine, assign 93.79 % on the same episodes;
# seed 1 (results/plan-2v3) 93.91 % at 75 minutes, level with assign, 94.52 % at 120.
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
  encoder: mlp
  layers: 3
  actor_width: 256
  critic_width: 128       # MAPPO's centralised critics
  rel_pos_scale: 30.0
  sort_intruders: true
  polar_inputs: true
  ego_frame: true
  velocity_commands: false
  intercept_inputs: true
  action: plan
  plan_modes: lookahead   # the modes of lookahead's variants' controllers (label oracle 97.8 %)
  decision_every: 1       # held 10 steps, lookahead's own labels win 89.8 % (docs/journal.md)
ppo:
  episodes: 256
  gamma: 0.999            # the success reward comes at an episode's end (up to 300 steps)
  lr: 0.0003
  target_kl: 0.02
  share_actor: false      # one network per defender, as DAgger trains them
  reward: success
  init_from: preset:2v3-plan  # the DAgger run trained first; or a run folder to start from
  init_minutes: 33.0      # the DAgger start's train.max_minutes
  critic_warmup: 8
  bc_coef: 0.3
  bc_decay: 1.0
train:
  method: mappo
  generations: 100000
  max_minutes: 120.0      # the DAgger start's 33 included: the issue's 2 hours of one core
  episodes_per_team: 8    # unused by mappo (the case preset's value)
  test_every: 4
  test_episodes: 1000     # x* is chosen on these: 1,000 for a choice among near-equal teams
  checkpoint_every: 4
  seed: 0
eval:
  episodes: 100000
  batch_size: 8192      # episodes per evaluation batch: fastest of 2048-16384 here (docs/experiments.md)
  seed: 0
