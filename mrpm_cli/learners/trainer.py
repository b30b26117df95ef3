"""The generation loop, the same for every method (its learner: ``learners/methods/``,
through the protocol of ``learners/protocol.py``).

A generation: the learner's fresh episodes (seeds from the run seed and the generation),
played in one scene batch with the learner's policy, every step's network inputs
(``policies/features.py``) computed once for the whole batch; the learner learns from
them; every ``train.test_every``-th generation a test of the learner's candidates, whose
best may become x*. The loop keeps the counters: environment steps count every scene step
of training episodes (tests excluded), for every method alike; gradient updates are the
learner's. ``state_dict()`` / ``load_state_dict()`` make a run resumable bit for bit.
With ``train.curriculum`` the loop plays the stages in turn (``curriculum.py``): the
scene, the network inputs and the learner are those of the current stage's case.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import torch
from torch import Tensor

from .. import rng
from ..config import Config, parse_case
from ..policies.features import ObservationFeatures
from ..policies.networks import TeamActors, population_policy
from ..policies.plan import PlanCommands
from ..scene import MRPE
from ..scene.rollout import play
from .curriculum import moves_on, stage_config
from .methods import LEARNERS
from .protocol import Learner, Played, StepInputs

_TEST_SEEDS = 1 << 31  # test episodes use episode indices from here, after training's

# the columns of every learner's metrics.h5, besides its own (``Learner.columns``)
CORE_COLUMNS = {
    "generation": "the generation (0-based)",
    "stage": "the train.curriculum stage the generation played (0-based; 0 without one)",
    "env_steps": "environment steps so far: every scene step of every training episode "
                 "(tests excluded)",
    "grad_updates": "gradient steps so far",
    "wall_time": "seconds of training so far (the generations themselves, summed over resumes)",
    "test_success_rate": "the tested candidate's success rate (NaN between tests)",
    "test_fitness": "the tested candidate's mean team fitness F_T (NaN between tests)",
    "test_damaged": "the tested candidate's intercepted intruders per test episode (NaN "
                    "between tests)",
    "best_test_fitness": "x*'s test F_T so far",
    "best_test_success_rate": "x*'s test success rate so far",
}


class Trainer:
    """All state of one training run; ``step()`` plays one generation and returns its
    metrics row. ``make_learner`` (default: ``cfg.train.method``'s learner) is called as
    ``make_learner(cfg, device, features, generator)``."""

    def __init__(self, cfg: Config, device: torch.device,
                 make_learner: Callable[..., Learner] | None = None):
        self.cfg, self.device = cfg, device
        self.stage, self.stage_start = 0, 0  # the curriculum stage, env steps before it
        self.slots = max([cfg.scene.n_def] + [parse_case(s.case)[0] for s in cfg.train.curriculum])
        self._play_stage()
        self.generator = torch.Generator().manual_seed(cfg.train.seed)  # every learner draw
        self.make_learner = make_learner or LEARNERS[cfg.train.method]
        self.learner = self.make_learner(self.stage_cfg, device, self.features, self.generator)
        self.generation = 0
        self.env_steps = 0
        self.grad_updates = 0
        self.wall_time = 0.0
        self.tests = 0
        self.best: Tensor | None = None  # x*: the team with the best test fitness so far
        self.best_test_fitness = -math.inf
        self.best_test_success = math.nan

    def _play_stage(self) -> None:
        """The scene, network inputs and plan commands of the current stage's case."""
        self.stage_cfg = cfg = stage_config(self.cfg, self.stage)
        self.env = MRPE(cfg.scene, self.device)
        self.features = ObservationFeatures.from_config(cfg.scene, cfg.net, self.device)
        if cfg.train.compile:
            self.features.compile_inputs()
        self.plan = PlanCommands.from_config(cfg, self.features)  # the tests' (net.action plan)

    def _next_stage(self) -> None:
        """On to the next curriculum stage: its scene, the learner carried over, x* anew."""
        self.stage += 1
        self.stage_start = self.env_steps
        self._play_stage()
        self.learner.next_stage(self.stage_cfg, self.features)
        self.best, self.best_test_fitness, self.best_test_success = None, -math.inf, math.nan

    # ------------------------------------------------------------------ one generation
    def step(self) -> dict[str, float | Tensor]:
        started = time.perf_counter()
        learner, cfg = self.learner, self.cfg
        n = learner.fresh_episodes
        fresh = rng.train_seeds(cfg.train.seed, self.generation * n, n, self.device)
        steps: list[StepInputs] = []
        act = learner.policy()

        def policy(state, obs: Tensor) -> Tensor:
            step = StepInputs(*self.features.inputs(obs))
            steps.append(step)
            return act(step.inputs, step.frame, state, obs)

        results = play(self.env, policy, learner.episode_seeds(fresh), self.stage_cfg.reward,
                       record=learner.records)
        self.env_steps += int(results.final_state.end_step.sum())
        row, updates = learner.learn(Played(self.generation, results, steps, self.env_steps))
        self.grad_updates += updates
        return self._end_generation(row, started)

    def _end_generation(self, row: dict, started: float) -> dict[str, float | Tensor]:
        """Count the generation, test every train.test_every-th, and complete its metrics
        row with the test values and the counters (``started``: when the generation began)."""
        generation = self.generation
        self.generation += 1
        test = self.test() if self.generation % self.cfg.train.test_every == 0 else None
        row.update(test_success_rate=test[0] if test else math.nan,
                   test_fitness=test[1] if test else math.nan,
                   test_damaged=test[2] if test else math.nan,
                   best_test_fitness=self.best_test_fitness,
                   best_test_success_rate=self.best_test_success)
        self.wall_time += time.perf_counter() - started
        row.update(generation=generation, stage=self.stage, env_steps=self.env_steps,
                   grad_updates=self.grad_updates, wall_time=self.wall_time)
        for key, value in row.items():  # per-slot values: the largest team's slots, NaN beyond
            if isinstance(value, Tensor) and value.dim() == 1 and len(value) < self.slots:
                row[key] = torch.cat([value, value.new_full((self.slots - len(value),), math.nan)])
        stages = self.cfg.train.curriculum
        if stages and moves_on(stages[self.stage], self.stage == len(stages) - 1,
                               self.env_steps - self.stage_start, row["test_success_rate"]):
            self._next_stage()
        return row

    # ------------------------------------------------------------------ tests and x*
    def test(self) -> tuple[float, float, float]:
        """Noise-free test episodes of every candidate on shared fresh seeds; the best by
        mean F_T may become x*. Returns that candidate's (SR, mean F_T, mean damaged
        intruders)."""
        cfg, n = self.stage_cfg, self.cfg.train.test_episodes
        teams = self.learner.candidates()
        actors = TeamActors.from_config(teams.shape[0], cfg.scene, cfg.net, self.device,
                                        features=self.features, plan=self.plan)
        actors.load_flat(teams)
        seeds = rng.train_seeds(cfg.train.seed, _TEST_SEEDS + self.tests * n, n, self.device)
        self.tests += 1
        res = play(self.env, population_policy(actors), seeds.repeat(teams.shape[0]), cfg.reward)
        fit = res.team_fitness.reshape(-1, n).mean(1)
        sr = res.success.reshape(-1, n).float().mean(1)
        damaged = res.damaged_intruders.reshape(-1, n).float().mean(1)
        k = int(fit.argmax())
        if float(fit[k]) > self.best_test_fitness:
            self.best = teams[k].clone()
            self.best_test_fitness, self.best_test_success = float(fit[k]), float(sr[k])
        return float(sr[k]), float(fit[k]), float(damaged[k])

    def best_team(self) -> Tensor:
        """x* (D,); before the first test, the first candidate (reading it changes nothing,
        so checkpoints never alter the run)."""
        return self.best if self.best is not None else self.learner.candidates()[0]

    # ------------------------------------------------------------------ checkpoints
    _COUNTERS = ("generation", "env_steps", "grad_updates", "wall_time", "tests", "best",
                 "best_test_fitness", "best_test_success", "stage", "stage_start")

    def state_dict(self) -> dict:
        """The counters, x*, the random generator's state and the learner's state."""
        return ({key: getattr(self, key) for key in self._COUNTERS}
                | {"rng": self.generator.get_state()} | self.learner.state_dict())

    def load_state_dict(self, state: dict) -> None:
        state = {"stage": 0, "stage_start": 0} | state  # (checkpoints from before curricula)
        if state["stage"] != self.stage:  # that stage's learner, its state loaded below
            self.stage = state["stage"]
            self._play_stage()
            self.learner = self.make_learner(self.stage_cfg, self.device, self.features,
                                             self.generator)
        for key in self._COUNTERS:
            setattr(self, key, state[key])
        self.generator.set_state(state["rng"])
        self.learner.load_state_dict(state)
