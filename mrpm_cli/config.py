"""Experiment configuration: one frozen dataclass per section, strict YAML presets.

Precedence is preset -> ``--case`` -> ``--set section.key=value`` -> ``validate()``.
Every value the paper or SPEC.md gives lives in a preset; code never hides a constant
that a researcher might want to change.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import yaml

from . import names
from .errors import ConfigError, echo
from .paths import check_path

PRESETS_DIR = Path(__file__).resolve().parent.parent / "presets"
METHODS = names.METHODS
DEFAULT_PRESET = "2v3"

# Bounds that hold for every config (checked by ``Config.validate``, with the reason in the
# message). Floats must be finite and at most FLOAT_LIMIT in size: the scene, rewards and
# networks compute in float32 (largest value 3.4e38), and sums over an episode of values
# beyond this overflow it into inf or NaN results. Integers must fit in int64 tensors.
FLOAT_LIMIT = 1e6
INT_LIMIT = 1 << 62
# At most MAX_TEAM defenders and MAX_TEAM intruders: every step checks each pair of agents
# for collisions and each defender observes 10 (N + M) values, so a batch's tensors grow
# with the square of the agents (64v64 at the default batch of 4096 episodes already holds
# 1.3 GB in one observation).
MAX_TEAM = 64
# At most MAX_STEPS steps per episode (scene.horizon / scene.dt): the rollout keeps every
# step's rewards of every episode of a batch.
MAX_STEPS = 100_000
# Episode numbers and evaluation seeds are packed into 64-bit episode seeds (rng.py): the
# low 32 bits count episodes, the seed selects one of 2^30 seed spaces.
MAX_EPISODES = 1 << 32
MAX_SEED = 1 << 30
MAX_BATCH = 1 << 20  # episodes played together (eval.batch_size)


@dataclass(frozen=True)
class SceneConfig:
    """The MRPE scene (SPEC §1, paper Table 2)."""

    n_def: int = 2  # defenders
    n_int: int = 3  # intruders
    arena: float = 200.0  # b_c, side of the square arena [0, b_c]^2
    center: tuple[float, float] = (100.0, 100.0)  # rho_c
    region_radius: float = 12.0  # d_c
    horizon: float = 30.0  # T, seconds
    dt: float = 0.1  # seconds per step
    def_a_max: float = 4.0
    def_v_max: float = 12.0
    int_a_max: float = 2.0
    int_v_max: float = 6.0
    d_col: float = 2.0  # collision distance
    d_nei: float = 15.0  # neighbour distance d (intruder rule and defender reward)
    def_spawn: tuple[float, float] = (0.0, 0.3)  # spawn distance from rho_c, fraction of R = b_c/2
    int_spawn: tuple[float, float] = (0.8, 1.0)
    intruders: str = "proposed"  # intruder strategy: proposed | random
    k_rho: float = 1.0  # Eq. 2 region attraction gains
    k_v: float = 3.0
    evasion_gain: float = 2.0  # g in Eq. 2; the paper's literal value is 1, preset uses a_max
    random_accel_std: float = 2.0  # std of the "random" intruders' Gaussian acceleration

    @property
    def n_agents(self) -> int:
        return self.n_def + self.n_int

    @property
    def n_steps(self) -> int:
        steps = self.horizon / self.dt
        return int(round(steps)) if math.isfinite(steps) else MAX_STEPS + 1

    @property
    def obs_dim(self) -> int:
        return 10 * self.n_agents

    @property
    def case(self) -> str:
        return f"{self.n_def}v{self.n_int}"

    def validate(self) -> None:
        _require(self.n_def >= 1, "scene.n_def must be at least 1")
        _require(self.n_int >= 1, "scene.n_int must be at least 1")
        _require(self.n_def <= MAX_TEAM and self.n_int <= MAX_TEAM,
                 f"scene.n_def and scene.n_int must be at most {MAX_TEAM}, not "
                 f"{self.n_def}v{self.n_int}: each step checks every pair of agents and each "
                 f"defender observes 10 values per agent, so memory grows with the square "
                 f"of the team")
        for name in ("arena", "region_radius", "horizon", "dt", "def_a_max", "def_v_max",
                     "int_a_max", "int_v_max", "d_col", "d_nei"):
            _require(getattr(self, name) > 0, f"scene.{name} must be positive")
        _require(self.dt <= self.horizon, "scene.dt must not exceed scene.horizon")
        steps = self.horizon / self.dt
        _require(steps <= MAX_STEPS,
                 f"scene.horizon / scene.dt is {steps:.4g} steps, at most {MAX_STEPS}: the "
                 f"rollout keeps every step of every episode of a batch")
        _require(abs(steps - self.n_steps) < 1e-6,
                 "scene.horizon must be a whole number of scene.dt steps")
        r = self.arena / 2
        cx, cy = self.center
        _require(r - self.region_radius >= 0 and 0 <= cx - self.region_radius
                 and cx + self.region_radius <= self.arena
                 and 0 <= cy - self.region_radius and cy + self.region_radius <= self.arena,
                 "scene.region_radius and scene.center put the region outside the arena")
        for name in ("def_spawn", "int_spawn"):
            lo, hi = getattr(self, name)
            _require(0 <= lo <= hi <= 1, f"scene.{name} must be [lo, hi] with 0 <= lo <= hi <= 1")
        _require(self.intruders in ("proposed", "random"),
                 f"scene.intruders must be 'proposed' or 'random', not "
                 f"{echo(repr(self.intruders))}")
        _require(self.evasion_gain >= 0 and self.random_accel_std >= 0 and self.k_rho >= 0
                 and self.k_v >= 0, "scene gains must not be negative")


@dataclass(frozen=True)
class RewardConfig:
    """Rewards (SPEC §2, Eqs. 12-15). Sharp values are multiples of the event time T_e."""

    variant: str = "full"  # full | u | ur | uc
    k_alpha: float = 2.0  # attention weight on the nearest intruder (Eq. 13)
    sv_arrive_nearest: float = -1.0  # (a) the defender's nearest intruder arrives: -T_e
    sv_arrive_other: float = -1.0  # (a) another intruder arrives: -T_e / N_int (times this)
    sv_intercept: float = 2.0  # (b) the nearest intruder is intercepted: +2 T_e
    sv_damaged: float = -2.0  # (c) the defender is damaged: -2 T_e
    sv_end: float = 5.0  # (d) episode end: +5 T_c on success, -5 T_c otherwise

    def validate(self) -> None:
        _require(self.variant in names.VARIANTS,
                 f"reward.variant must be one of {', '.join(names.VARIANTS)}, not "
                 f"{echo(repr(self.variant))}")


@dataclass(frozen=True)
class NetConfig:
    """Actor and critic networks (SPEC §4; the paper's Table 3 is missing from its text)."""

    layers: int = 5  # dense layers in actor and critic (paper: 5)
    actor_width: int = 64  # hidden units per layer (not given by the paper)
    critic_width: int = 64
    # Factor on the relative-position inputs rho_ij / b_c of actors and critics (the
    # observation itself stays as SPEC §1): 1 is the paper's input; larger values let an
    # actor resolve an intruder a few units away without first growing huge weights.
    rel_pos_scale: float = 1.0
    # Intruder blocks of the network input ordered nearest first, and each other agent's
    # distance and unit direction appended (policies/features.py). Off is the paper's input.
    sort_intruders: bool = False
    polar_inputs: bool = False
    # Network inputs and actor outputs in each defender's frame toward its nearest running
    # intruder (policies/features.py). Off is the paper's world frame.
    ego_frame: bool = False
    # With ego_frame: the actor's command is a velocity (in units of def_v_max), flown by
    # velocity control at full acceleration, instead of an acceleration. Off is the paper's.
    velocity_commands: bool = False
    # Per intruder, every defender's predicted intercept time and the intruder's arrival
    # time appended to the inputs (policies/features.py). Off is the paper's input.
    intercept_inputs: bool = False
    # Network structure (policies/networks.py): "mlp" is the paper's dense MLP on the whole
    # input; "entity" an entity encoder, one MLP shared over the intruders and one over the
    # other defenders, pooled (masked mean and max), then the MLP head: the same size for any
    # team sizes, and a team trained on one case plays another
    encoder: str = "mlp"
    embed_width: int = 32  # units of the entity encoder's token embeddings
    # With the entity encoder and intercept_inputs: every other defender's intercept time to
    # every intruder as (defender, intruder) pair inputs, read by the actors' pair encoder
    # (policies/networks.py), where the intruder tokens hold only the other defenders'
    # best time. Off: the pooled tokens alone.
    mate_times: bool = False
    layer_norm: bool = False  # LayerNorm (no parameters) before every hidden ReLU
    # What an actor outputs (policies/plan.py): "accel" is the paper's 5 action values;
    # "plan" logits over (intruder, mode), modes pursue or hold at one of the case assign's
    # hold_radii, flown by assign's controller (Assign.fly); needs --method dagger
    action: str = "accel"
    decision_every: int = 1  # with action plan: steps a choice is held (1: chosen every step)
    # with action plan: whose controllers the modes are, assign's alone (pursue, its hold
    # radii) or each distinct one of lookahead's variants (policies/plan.py)
    plan_modes: str = "assign"

    def validate(self) -> None:
        _require(self.action in ("accel", "plan"),
                 f"net.action must be 'accel' or 'plan', not {echo(repr(self.action))}")
        _require(self.decision_every >= 1, "net.decision_every must be at least 1")
        _require(self.plan_modes in ("assign", "lookahead"),
                 f"net.plan_modes must be 'assign' or 'lookahead', not {echo(repr(self.plan_modes))}")
        _require(self.encoder in ("mlp", "entity"),
                 f"net.encoder must be 'mlp' or 'entity', not {echo(repr(self.encoder))}")
        _require(self.embed_width >= 1, "net.embed_width must be positive")
        _require(not self.mate_times or (self.encoder == "entity" and self.intercept_inputs),
                 "net.mate_times needs net.encoder: entity and net.intercept_inputs: true")
        _require(self.layers >= 2, "net.layers must be at least 2")
        _require(self.actor_width >= 1 and self.critic_width >= 1, "net widths must be positive")
        _require(self.rel_pos_scale > 0, "net.rel_pos_scale must be positive")
        _require(self.ego_frame or not self.velocity_commands,
                 "net.velocity_commands needs net.ego_frame: true")


@dataclass(frozen=True)
class MADDPGConfig:
    """MADDPG (Eqs. 9-10); paper values in presets/paper.yaml."""

    gamma: float = 0.95
    lr_actor: float = 0.02
    lr_critic: float = 0.02
    buffer_size: int = 500_000
    batch_size: int = 256
    tau: float = 0.01  # soft target update rate (not given by the paper; MADDPG's original)
    noise_std: float = 0.1  # Gaussian exploration noise on actions, then clipped to [0, 1]
    grad_clip: float = 0.5  # gradient-norm clip of actor and critic steps (0: none)
    action_reg: float = 0.001  # weight of the actors' squared pre-sigmoid outputs in their loss
    updates_per_generation: int = 50  # gradient steps of x_PG per generation
    episodes_per_generation: int = 1  # exploration episodes x_PG plays per generation
    warmup: int = 1000  # transitions in the buffer before the first update
    n_step: int = 1  # steps summed per TD target (1: the paper's one-step target; learners/returns.py)
    # TD3's three changes (MATD3), all off in the paper's MADDPG: a second critic per defender
    # and the smaller target of the two; Gaussian noise (this std, clipped to 2.5 std) on the
    # target actions; actor and target updates every policy_delay-th gradient step
    twin_critics: bool = False
    target_noise: float = 0.0
    policy_delay: int = 1
    # Exploration noise drawn once per x_PG episode, uniform in [noise_std_min, noise_std]
    # (FastTD3's mixed noise); negative: every episode plays noise_std
    noise_std_min: float = -1.0
    # A distributional critic (C51, Bellemare et al. 2017) with this many atoms on
    # [v_min, v_max]; 1 is the paper's scalar critic
    critic_atoms: int = 1
    v_min: float = -100.0
    v_max: float = 100.0

    def validate(self) -> None:
        _require(0 <= self.gamma <= 1, "maddpg.gamma must be in [0, 1]")
        _require(self.lr_actor > 0 and self.lr_critic > 0, "maddpg learning rates must be positive")
        _require(self.buffer_size >= 1 and self.batch_size >= 1,
                 "maddpg.buffer_size and maddpg.batch_size must be positive")
        _require(0 < self.tau <= 1, "maddpg.tau must be in (0, 1]")
        _require(self.noise_std >= 0, "maddpg.noise_std must not be negative")
        _require(self.grad_clip >= 0 and self.action_reg >= 0,
                 "maddpg.grad_clip and maddpg.action_reg must not be negative")
        _require(self.updates_per_generation >= 0 and self.episodes_per_generation >= 1
                 and self.warmup >= 0, "maddpg update and episode counts must be positive")
        _require(self.n_step >= 1, "maddpg.n_step must be at least 1")
        _require(self.target_noise >= 0, "maddpg.target_noise must not be negative")
        _require(self.policy_delay >= 1, "maddpg.policy_delay must be at least 1")
        _require(self.noise_std_min <= self.noise_std,
                 "maddpg.noise_std_min must not exceed maddpg.noise_std")
        _require(self.critic_atoms == 1 or self.critic_atoms >= 3,
                 "maddpg.critic_atoms must be 1 (a scalar critic) or at least 3")
        _require(self.v_min < self.v_max, "maddpg.v_min must be below maddpg.v_max")


@dataclass(frozen=True)
class PPOConfig:
    """MAPPO and IPPO (not in the paper; learners/ppo.py): the tuned values of both presets."""

    episodes: int = 256  # parallel whole episodes per iteration (one iteration = one generation)
    gamma: float = 0.99
    gae_lambda: float = 0.95
    lr: float = 0.001  # actor and critic (Adam)
    anneal_lr: bool = False  # linear to 0 over train.generations (or train.max_env_steps)
    epochs: int = 3  # passes over each iteration's samples
    minibatch: int = 4096  # (episode, step) rows per gradient step, every defender of each
    clip: float = 0.2  # the surrogate's ratio clip
    value_clip: float = 0.0  # clip of the value change around the old value (0: none)
    value_coef: float = 0.5
    entropy_coef: float = 0.0
    grad_clip: float = 0.5  # gradient-norm clip (0: none)
    target_kl: float = 0.0  # stop an iteration's epochs once the approximate KL passes it (0: never)
    init_log_std: float = 0.0  # the Gaussian's log std on the actors' pre-sigmoid outputs at the start
    share_actor: bool = True  # one actor for all defenders, told its slot (else one per defender)
    value_norm: bool = True  # the critics learn returns standardised by running statistics
    # plan-level actors (net.action plan; learners/methods/ppo.py): a run folder whose x*
    # starts the actors ("": a fresh start), or "preset:NAME", a run of that preset with this
    # run's seed trained first in RUN/start/ (runs/training.py; init_minutes > 0 its
    # train.max_minutes); iterations of critics alone with the actors frozen, and a
    # behaviour-cloning term toward the starting team, its weight bc_coef times bc_decay
    # per iteration after the warm-up
    init_from: str = ""
    init_minutes: float = 0.0
    # what PPO maximises: "variant", the run's reward (reward.variant); "success", 1 at each
    # defender's last step of a won episode (Definition 1), else 0: SR itself
    reward: str = "variant"
    critic_warmup: int = 0
    bc_coef: float = 0.0
    bc_decay: float = 1.0

    def validate(self) -> None:
        _require(self.episodes >= 1 and self.epochs >= 1 and self.minibatch >= 1,
                 "ppo.episodes, ppo.epochs and ppo.minibatch must be at least 1")
        _require(self.episodes <= MAX_BATCH, f"ppo.episodes must be at most {MAX_BATCH} (the "
                 f"episodes of an iteration are played at once, every step of each held in memory)")
        _require(0 <= self.gamma <= 1 and 0 <= self.gae_lambda <= 1,
                 "ppo.gamma and ppo.gae_lambda must be in [0, 1]")
        _require(self.lr > 0, "ppo.lr must be positive")
        _require(self.clip > 0, "ppo.clip must be positive")
        for name in ("value_clip", "value_coef", "entropy_coef", "grad_clip", "target_kl"):
            _require(getattr(self, name) >= 0, f"ppo.{name} must not be negative")
        _require(-5 <= self.init_log_std <= 2, "ppo.init_log_std must be in [-5, 2]")
        _require(self.reward in ("variant", "success"),
                 f"ppo.reward must be 'variant' or 'success', not {echo(repr(self.reward))}")
        _require(self.critic_warmup >= 0, "ppo.critic_warmup must not be negative")
        _require(self.bc_coef >= 0, "ppo.bc_coef must not be negative")
        _require(0 < self.bc_decay <= 1, "ppo.bc_decay must be in (0, 1]")
        _require(self.bc_coef == 0 or self.init_from,
                 "ppo.bc_coef clones the team ppo.init_from starts from: set ppo.init_from")
        _require(self.init_minutes >= 0, "ppo.init_minutes must not be negative")
        _require(self.init_minutes == 0 or self.init_from.startswith(START_PRESET),
                 f"ppo.init_minutes is the budget of a start ppo.init_from {START_PRESET}NAME "
                 f"trains: set ppo.init_from {START_PRESET}NAME")


@dataclass(frozen=True)
class DEConfig:
    """Differential evolution over teams (Eqs. 6-8)."""

    population: int = 10  # n_p teams
    f_s: float = 0.48  # scaling factor
    c_r: float = 0.25  # crossover probability

    def validate(self) -> None:
        _require(self.population >= 4, "de.population must be at least 4 (rand/1 needs 3 donors)")
        _require(0 < self.f_s <= 2, "de.f_s must be in (0, 2]")
        _require(0 <= self.c_r <= 1, "de.c_r must be in [0, 1]")


@dataclass(frozen=True)
class DAggerConfig:
    """DAgger for plan-level actors (not in the paper; learners/methods/dagger.py)."""

    episodes: int = 64  # training episodes per generation, played in one batch
    teacher: str = "lookahead"  # who labels the states: lookahead | assign
    label_every: int = 10  # the states of every this many steps are labelled
    beta: float = 0.5  # share of a generation's episodes flown by assign at generation 0
    beta_decay: float = 0.5  # beta is multiplied by this every generation
    dataset: int = 100_000  # labelled states kept (the newest)
    updates: int = 200  # cross-entropy minibatch steps per generation
    batch_size: int = 512  # labelled states per minibatch step
    lr: float = 0.001  # Adam

    def validate(self) -> None:
        _require(self.teacher in ("lookahead", "assign"),
                 f"dagger.teacher must be 'lookahead' or 'assign', not {echo(repr(self.teacher))}")
        _require(1 <= self.episodes <= MAX_BATCH, f"dagger.episodes must be in 1..{MAX_BATCH}")
        for name in ("label_every", "dataset", "batch_size"):
            _require(getattr(self, name) >= 1, f"dagger.{name} must be at least 1")
        _require(self.updates >= 0, "dagger.updates must not be negative")
        _require(0 <= self.beta <= 1 and 0 <= self.beta_decay <= 1,
                 "dagger.beta and dagger.beta_decay must be in [0, 1]")
        _require(self.lr > 0, "dagger.lr must be positive")


@dataclass(frozen=True)
class StageConfig:
    """One stage of ``train.curriculum`` (``learners/curriculum.py``): the run's scene and
    rewards at this case's team sizes, until the move-on rule holds."""

    case: str  # NvM, e.g. 1v2
    success_rate: float = 0.0  # move on at the first test with at least this SR (0: none)
    max_env_steps: int = 0  # move on once the stage has played this many env steps (0: no cap)

    def validate(self, where: str, last: bool) -> None:
        try:
            n_def, n_int = parse_case(self.case)
        except ConfigError as exc:
            raise ConfigError(f"{where}.case: {exc}") from None
        _require(n_def <= MAX_TEAM and n_int <= MAX_TEAM,
                 f"{where}.case {echo(self.case)}: team sizes must be at most {MAX_TEAM}")
        _require(0 <= self.success_rate <= 1, f"{where}.success_rate must be in [0, 1]")
        _require(0 <= self.max_env_steps <= INT_LIMIT,
                 f"{where}.max_env_steps must be in 0..2^62")
        rule = self.success_rate > 0 or self.max_env_steps > 0
        if last:
            _require(not rule, f"{where} is the last stage, which trains to the end of the "
                     f"run (train.generations, max_env_steps, max_minutes): it takes no "
                     f"success_rate or max_env_steps")
        else:
            _require(rule, f"{where} needs a success_rate or a max_env_steps to move on by")


@dataclass(frozen=True)
class TrainConfig:
    """The training run: method, budget, tests and checkpoints."""

    method: str = "mrpm"  # mrpm | mrpm-we | maddpg | de | mappo | ippo | dagger
    generations: int = 3_500_000  # the paper's; tuned presets give a laptop budget
    max_env_steps: int = 0  # stop early once this many scene steps were played (0: no cap)
    # stop early once the generations took this many minutes of wall time (0: no cap; the
    # time of the generations themselves, summed over resumes, as metrics.h5's wall_time)
    max_minutes: float = 0.0
    # compile the network-input transform with torch.compile (inductor; on the CPU it needs a
    # C compiler) for the rollouts and tests; the same numbers as eager to rounding, a few
    # minutes of compiling once per process, then about 3x faster inputs (docs/learners.md)
    compile: bool = False
    # MADDPG alone also plays the 2 n_p K episodes the population plays in MRPM (with x_PG and
    # noise), so all gradient methods see equal environment steps per generation
    equal_episodes: bool = True
    episodes_per_team: int = 1  # K episodes per team and generation (paper: 1)
    sync_every: int = 1  # generations between x_PG / x_e insertions into the population
    test_every: int = 10  # generations between tests of the best team (paper: 10)
    test_episodes: int = 100  # noise-free episodes per test
    checkpoint_every: int = 50  # generations between checkpoints
    keep_checkpoints: int = 2  # newest checkpoints kept
    seed: int = 0
    # stages over team sizes (``learners/curriculum.py``; needs net.encoder entity): a list of
    # {case, success_rate, max_env_steps}, the last one the run's own case; empty: none
    curriculum: tuple[StageConfig, ...] = ()

    def validate(self) -> None:
        _require(self.method in METHODS,
                 f"train.method must be one of {', '.join(METHODS)}, not "
                 f"{echo(repr(self.method))}")
        _require(self.max_env_steps >= 0, "train.max_env_steps must not be negative")
        _require(self.max_minutes >= 0, "train.max_minutes must not be negative")
        for name in ("sync_every", "test_every", "test_episodes", "checkpoint_every",
                     "keep_checkpoints"):
            _require(getattr(self, name) >= 1, f"train.{name} must be at least 1")
        _require(self.generations >= 1, "train.generations must be at least 1")
        _require(self.episodes_per_team >= 1, "train.episodes_per_team must be at least 1")
        _require(0 <= self.seed < MAX_SEED, "train.seed must be in [0, 2^30)")
        for i, stage in enumerate(self.curriculum):
            stage.validate(f"train.curriculum[{i}]", last=i == len(self.curriculum) - 1)


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation settings (SPEC §5)."""

    episodes: int = 10_000
    batch_size: int = 4096  # episodes played together
    seed: int = 0  # evaluation seed; its episodes lie in a space disjoint from training (rng.py)

    def validate(self) -> None:
        _require(1 <= self.episodes <= MAX_EPISODES,
                 "eval.episodes must be in 1..2^32 (episode numbers are 32 bits, rng.py)")
        _require(1 <= self.batch_size <= MAX_BATCH,
                 f"eval.batch_size must be in 1..{MAX_BATCH} (the episodes of a batch are "
                 f"played at once, every step of each held in memory)")
        _require(0 <= self.seed < MAX_SEED, "eval.seed must be in [0, 2^30)")


@dataclass(frozen=True)
class ScriptedConfig:
    """The scripted defenders' settings (docs/baselines.md)."""

    # a YAML file of assign's settings and lookahead's variants (policies/settings.py); "":
    # the case's own presets/scripted/<NvM>.yaml, or presets/scripted/default.yaml
    settings: str = ""
    replan_every: int = 0  # lookahead re-plans every this many steps (0: at the first only)

    def validate(self) -> None:
        _require(self.replan_every >= 0, "scripted.replan_every must not be negative")


@dataclass(frozen=True)
class Config:
    """One experiment: every section, resolved."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    net: NetConfig = field(default_factory=NetConfig)
    maddpg: MADDPGConfig = field(default_factory=MADDPGConfig)
    de: DEConfig = field(default_factory=DEConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    dagger: DAggerConfig = field(default_factory=DAggerConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    scripted: ScriptedConfig = field(default_factory=ScriptedConfig)

    def validate(self) -> "Config":
        """The one check of every value (presets, overrides, stored run configs): numbers
        finite and in range first, then each section's own rules, then the rules across
        sections. Returns self; raises ConfigError with a one-line message."""
        for f in fields(self):
            _check_numbers(getattr(self, f.name), f.name, float)
        for f in fields(self):
            getattr(self, f.name).validate()
        for f in fields(self):  # after the sections' own bounds, which say more
            _check_numbers(getattr(self, f.name), f.name, int)
        _require(not (self.train.method == "mappo" and self.net.encoder == "entity"),
                 "train.method mappo has no centralised critic with net.encoder entity (each "
                 "defender's entity critic reads its own tokens, which is ippo): use "
                 "--method ippo, or net.encoder=mlp")
        if self.train.curriculum:
            _require(self.net.encoder == "entity",
                     "train.curriculum needs net.encoder entity (the MLP's input size "
                     "depends on the team sizes)")
            last = parse_case(self.train.curriculum[-1].case)
            _require(last == (self.scene.n_def, self.scene.n_int),
                     f"the last stage of train.curriculum must be the run's case "
                     f"{self.scene.case}, not {echo(self.train.curriculum[-1].case)}")
        _require(self.train.method != "dagger" or self.net.action == "plan",
                 "train.method dagger trains plan-level actors: use it with net.action=plan")
        _require(self.net.action != "plan" or self.train.method in ("dagger", "mappo", "ippo"),
                 "net.action=plan is trained by --method dagger, mappo or ippo (a categorical "
                 "head), not " + echo(self.train.method))
        if self.net.action == "plan" and self.train.method in ("mappo", "ippo"):
            _require(not self.ppo.share_actor and self.net.decision_every == 1,
                     "plan-level PPO actors are one network per defender choosing every step: "
                     "set ppo.share_actor=false and net.decision_every=1")
            _require(not self.train.curriculum,
                     "train.curriculum does not resize plan-level PPO actors")
        _require(not self.ppo.init_from or (self.net.action == "plan"
                                             and self.train.method in ("mappo", "ippo")),
                 "ppo.init_from starts plan-level PPO actors (net.action=plan, --method "
                 "mappo or ippo)")
        return self

    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))


def _check_numbers(section: Any, name: str, kind: type) -> None:
    """Every float (``kind`` float) of a section finite and at most FLOAT_LIMIT in size, or
    every integer (``kind`` int) within INT_LIMIT (see their comments for why)."""
    for f in fields(section):
        value = getattr(section, f.name)
        for v in value if isinstance(value, tuple) else (value,):
            if isinstance(v, bool) or not isinstance(v, kind):
                continue
            if isinstance(v, float):
                _require(math.isfinite(v), f"{name}.{f.name} must be a finite number, not {v}")
                _require(abs(v) <= FLOAT_LIMIT,
                         f"{name}.{f.name} is {v:.4g}, beyond +-{FLOAT_LIMIT:.0e}: the scene "
                         f"and the learners compute in float32")
            elif isinstance(v, int):
                _require(abs(v) <= INT_LIMIT, f"{name}.{f.name} is too large (at most 2^62)")


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# ---------------------------------------------------------------- building from data

# A number as people write it. YAML 1.1 (PyYAML) reads 1e-1, 1E5 or 5e+2 as strings (its
# floats need a dot); these are read as the numbers they are.
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _number(value: Any) -> Any:
    """``value``, or the float a numeric string such as '1e-1' spells."""
    if isinstance(value, str) and len(value) <= 100 and _NUMBER.match(value.strip()):
        return float(value)
    return value


def _coerce(value: Any, typ: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``typ``; ints are accepted for floats, and
    numbers written as strings ('1e-1') for both."""
    origin = typing.get_origin(typ)
    if origin is tuple and typing.get_args(typ)[1:] == (Ellipsis,):  # a list of sections
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {echo(repr(value))}")
        item = typing.get_args(typ)[0]
        return tuple(_build_section(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin is tuple:
        args = typing.get_args(typ)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(f"{where} must be a list of {len(args)} numbers, "
                              f"got {echo(repr(value))}")
        return tuple(_coerce(v, a, where) for v, a in zip(value, args))
    if typ is float:
        value = _number(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {echo(repr(value))}")
        try:
            return float(value)
        except OverflowError:  # an int beyond float range
            raise ConfigError(f"{where} is too large") from None
    if typ is int:
        value = _number(value)
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{where} must be an integer, got {echo(repr(value))}")
        return value
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {echo(repr(value))}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {echo(repr(value))}")
        return value
    raise TypeError(f"unsupported config type {typ!r}")  # a programming error, not user input


def _section_types(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in fields(cls)}


def _build_section(cls: type, data: Any, name: str) -> Any:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"section '{name}' must be a mapping")
    types = _section_types(cls)
    unknown = sorted(map(str, set(data) - set(types)))
    if unknown:
        raise ConfigError(f"unknown key '{name}.{echo(unknown[0])}' (known: {', '.join(types)})")
    missing = [f.name for f in fields(cls) if f.name not in data
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{name} needs the key '{missing[0]}'")
    return cls(**{k: _coerce(v, types[k], f"{name}.{k}") for k, v in data.items()})


def from_dict(data: Any) -> Config:
    """A Config from plain data (a parsed preset); unknown sections or keys are errors."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("a preset must be a YAML mapping of sections")
    sections = _section_types(Config)
    unknown = sorted(map(str, set(data) - set(sections)))
    if unknown:
        raise ConfigError(f"unknown section '{echo(unknown[0])}' (known: {', '.join(sections)})")
    return Config(**{name: _build_section(cls, data.get(name), name)
                     for name, cls in sections.items()})


# Keys that were removed, with the value at which they changed nothing (None: any value did
# nothing on its own). A run folder written before their removal still loads when they
# hold that value; otherwise it is refused.
RETIRED = {("net", "prior"): "none", ("net", "prior_scale"): None,
           ("maddpg", "demo_episodes"): 0, ("maddpg", "demo_teacher"): None,
           ("maddpg", "demo_batch"): None, ("maddpg", "bc_weight"): 0.0,
           ("dagger", "student_first"): False, ("dagger", "labels"): "first"}


def without_retired(data: Any) -> Any:
    """A run's saved config (plain data) without the retired keys that did nothing in it."""
    if not isinstance(data, dict):
        return data
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for (section, key), off in RETIRED.items():
        values = out.get(section)
        if isinstance(values, dict) and key in values:
            if off is not None and values[key] != off:
                raise ConfigError(f"{section}.{key}: {values[key]!r} was removed from mrpm "
                                  f"(docs/journal.md); this run cannot be rebuilt")
            del values[key]
    return out


def resolve_preset(preset: str | Path | None) -> Path:
    """A preset name (``2v3``, ``smoke``) or a path to a YAML file."""
    if preset is None:
        preset = DEFAULT_PRESET
    path = check_path(preset, "preset")
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"preset file not found: {echo(path)}")
        return path
    named = PRESETS_DIR / f"{preset}.yaml"
    if not check_path(named, "preset").is_file():
        known = sorted(p.stem for p in PRESETS_DIR.glob("*.yaml"))
        raise ConfigError(f"unknown preset '{echo(preset)}' (known: {', '.join(known)}, "
                          f"or a .yaml path)")
    return named


def load_preset(preset: str | Path | None) -> Config:
    path = resolve_preset(preset)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"preset {echo(path)} is not valid YAML{at}") from None
    except (ValueError, RecursionError):  # e.g. an integer of 10^5 digits, [[[[...]]]]
        raise ConfigError(f"preset {echo(path)} holds a value that cannot be read") from None
    except OSError as exc:
        raise ConfigError(f"cannot read preset {echo(path)}: {exc.strerror or exc}") from None
    try:
        return from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"preset {echo(path)}: {exc}") from None


_CASE = re.compile(r"^\s*(\d{1,30})\s*v\s*(\d{1,30})\s*$", re.IGNORECASE | re.ASCII)


def parse_case(case: str) -> tuple[int, int]:
    """``"3v5"`` -> (3, 5); team sizes beyond MAX_TEAM are refused by the validation."""
    m = _CASE.match(case)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise ConfigError(f"unknown case '{echo(case)}': write it as NvM with N, M >= 1, "
                          f"e.g. 2v3")
    return int(m.group(1)), int(m.group(2))


def apply_override(cfg: Config, assignment: str) -> Config:
    """Apply one ``section.key=value`` override; the value is parsed as YAML."""
    if "=" not in assignment:
        raise ConfigError(f"override '{echo(assignment)}' must look like section.key=value")
    key, raw = assignment.split("=", 1)
    parts = key.strip().split(".")
    if len(parts) != 2:
        raise ConfigError(f"override key '{echo(key)}' must look like section.key")
    section, name = parts
    sections = _section_types(Config)
    if section not in sections:
        raise ConfigError(f"unknown section '{echo(section)}' in override "
                          f"(known: {', '.join(sections)})")
    types = _section_types(sections[section])
    if name not in types:
        raise ConfigError(f"unknown key '{section}.{echo(name)}' (known: {', '.join(types)})")
    try:
        value = yaml.safe_load(raw)
    except (yaml.YAMLError, ValueError, RecursionError):
        raise ConfigError(f"cannot parse the value in override '{echo(assignment)}'") from None
    value = _coerce(value, types[name], f"{section}.{name}")
    return replace(cfg, **{section: replace(getattr(cfg, section), **{name: value})})


def build_config(preset: str | Path | None = None, case: str | None = None,
                 overrides: typing.Sequence[str] = ()) -> Config:
    """Preset, then case, then overrides, then validation: the one way to make a Config."""
    cfg = load_preset(preset)
    if case is not None:
        n_def, n_int = parse_case(case)
        cfg = replace(cfg, scene=replace(cfg.scene, n_def=n_def, n_int=n_int))
    for assignment in overrides:
        cfg = apply_override(cfg, assignment)
    cfg = cfg.validate()
    start_config(cfg)  # a start from a preset: that preset checked too (a run's own start/
    return cfg         # holds its config once made, so a saved config does not read presets)


BUDGET = ("generations", "max_env_steps", "max_minutes")  # train's keys that say when a run ends


def extends(old: Config, new: Config) -> bool:
    """Whether ``new`` is ``old`` with a larger budget (train.generations, max_env_steps,
    max_minutes; 0 caps nothing) and nothing else changed: a run of ``old`` goes on as
    one of ``new`` by resuming."""
    def cap(cfg: Config, key: str) -> float:
        v = getattr(cfg.train, key)
        return math.inf if v == 0 and key != "generations" else v

    same = replace(new, train=replace(new.train, **{k: getattr(old.train, k) for k in BUDGET}))
    return same == old and all(cap(new, k) >= cap(old, k) for k in BUDGET)


START_PRESET = "preset:"  # ppo.init_from's prefix for a start the run trains itself,
START = "start"  # in this folder inside the run's (runs/training.py)


def start_config(cfg: Config) -> Config | None:
    """The config of the run that ``ppo.init_from preset:NAME`` trains before ``cfg``'s:
    preset NAME with ``cfg``'s seed (and ``ppo.init_minutes`` as its train.max_minutes);
    None when the run starts otherwise. ConfigError for a start that is not a plan-level
    team of the same case, or that would itself train a start."""
    spec = cfg.ppo.init_from
    if not spec.startswith(START_PRESET):
        return None
    name = spec[len(START_PRESET):].strip()
    where = f"ppo.init_from {echo(spec)}"
    _require(bool(name), f"{where}: name a preset after {START_PRESET!r}")
    try:
        start = load_preset(name)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    _require(not start.ppo.init_from.startswith(START_PRESET),
             f"{where}: that preset trains a start of its own (one start at most)")
    sets = [f"train.seed={cfg.train.seed}"] + (
        [f"train.max_minutes={cfg.ppo.init_minutes}"] if cfg.ppo.init_minutes > 0 else [])
    try:
        start = build_config(name, None, sets)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    _require(start.scene.case == cfg.scene.case and start.net.action == "plan",
             f"{where}: its team plays {start.scene.case} with net.action "
             f"{start.net.action}, this run {cfg.scene.case} with plan")
    return start


def with_eval(cfg: Config, episodes: int | None = None, seed: int | None = None) -> Config:
    """``cfg`` with a command's ``--episodes`` and evaluation ``--seed`` as eval.episodes
    and eval.seed (None: keep), validated like every other value."""
    changes = {k: v for k, v in (("episodes", episodes), ("seed", seed)) if v is not None}
    return replace(cfg, eval=replace(cfg.eval, **changes)).validate()


def to_yaml(cfg: Config) -> str:
    return yaml.safe_dump(cfg.to_dict(), sort_keys=False)


def load_config(preset: str | None, case: str | None, overrides: list[str] | None) -> Config:
    """The case's own preset when it has one (2v3, 3v5), else the default."""
    if preset is None and case is not None:
        n_def, n_int = parse_case(case)
        if (PRESETS_DIR / f"{n_def}v{n_int}.yaml").is_file():
            preset = f"{n_def}v{n_int}"
    return build_config(preset, case, overrides or ())
