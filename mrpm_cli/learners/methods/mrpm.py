"""MRPM and MRPM-we (SPEC §4, the paper's Fig. 2): DE's population (``de.py``), MADDPG's
x_PG (``maddpg.py``) and the elite step, over one scene batch.

A generation:

1. Every parent and trial team plays K episodes on shared fresh seeds, noise-free, and
   x_PG its exploration episodes, all in one scene batch (the population's first). Every
   transition of every episode goes to the replay buffer.
2. DE selection makes the new population.
3. Every ``train.sync_every``-th generation, the elite step (``elite.py``): x_PG replaces
   the population's worst team and, for MRPM, x_e (for each slot the actor with the best
   F_m) the second-worst; the inserted teams have no fitness until they have played.
4. DE mutation and crossover make the next trials.
5. MADDPG updates x_PG from the buffer.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from ...config import Config
from ...policies.features import ObservationFeatures
from ...policies.networks import compose_flat
from ..elite import replace_weakest, select_elites
from ..protocol import Act, Played, episode_metrics
from .de import DELearner
from .maddpg import MADDPGLearner


class MRPMLearner:
    """DE's population and x_PG; ``elite`` (MRPM) inserts x_e as well as x_PG (MRPM-we
    inserts x_PG only)."""

    columns = DELearner.columns | MADDPGLearner.columns
    records = True

    def __init__(self, cfg: Config, device: torch.device, features: ObservationFeatures,
                 generator: torch.Generator):
        self.population = DELearner(cfg, device, features, generator)
        self.pg = MADDPGLearner(cfg, device, features, generator,
                                episodes=cfg.maddpg.episodes_per_generation)
        self.elite = cfg.train.method == "mrpm"
        self.sync_every, self.n_def = cfg.train.sync_every, cfg.scene.n_def
        self.fresh_episodes = self.population.fresh_episodes + self.pg.fresh_episodes

    def episode_seeds(self, fresh: Tensor) -> Tensor:
        cut = self.population.fresh_episodes
        return torch.cat([self.population.episode_seeds(fresh[:cut]),
                          self.pg.episode_seeds(fresh[cut:])])

    def policy(self) -> Act:
        cut = self.population.n_episodes
        population, pg, gen = self.population, self.pg.pg, self.pg.generator
        noise = self.pg.noise_scales()

        def act(x: Tensor, frame: Tensor | None, state, obs) -> Tensor:
            # the accel actors read neither the state nor the observations; both parts' own
            # frame commands go to the world frame in one pass (the same values per row)
            own = torch.cat([population.own_actions(x[:cut]), pg.explore_own(x[cut:], gen, noise)])
            return population.actors.to_world(own, frame)

        return act

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        self.pg.remember(played)
        metrics = episode_metrics(played.results, slice(self.population.n_episodes, None), "pg")
        metrics |= self.population.select(played.results)
        if (played.generation + 1) % self.sync_every == 0:
            self._insert()
        self.population.next_trials()
        losses, steps = self.pg.update()
        return metrics | losses, steps

    def _insert(self) -> None:
        """The elite step: x_PG (and x_e) in place of the weakest teams."""
        pop, fit = self.population.pop, self.population.fitness
        choice = select_elites(self.population.member_fitness, fit)
        x_e = compose_flat(pop, self.n_def, choice.best_per_slot) if self.elite else None
        inserted = [choice.worst] + ([choice.second_worst] if self.elite else [])
        self.population.pop = replace_weakest(pop, choice, x_e, self.pg.team())
        self.population.fitness = fit.clone()
        self.population.fitness[inserted] = -math.inf  # no fitness until they have played

    def next_stage(self, cfg: Config, features: ObservationFeatures) -> None:
        self.population.next_stage(cfg, features)
        self.pg.next_stage(cfg, features)
        self.n_def = cfg.scene.n_def

    def candidates(self) -> Tensor:
        return torch.cat([self.population.candidates(), self.pg.candidates()])

    def state_dict(self) -> dict:
        return self.population.state_dict() | self.pg.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.population.load_state_dict(state)
        self.pg.load_state_dict(state)
