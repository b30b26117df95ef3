"""MADDPG alone (``--method maddpg``), and the gradient learner of MRPM and MRPM-we
(``mrpm.py``): x_PG, its critics and the replay buffer (``learners/maddpg.py``).

A generation: x_PG plays its exploration episodes with Gaussian noise on its outputs (a
std per episode, ``maddpg.noise_std_min``..``noise_std``); every live step of every
episode of the batch goes to the buffer with its reward summed over ``maddpg.n_step``
steps and the network inputs the rollout computed; then, once the buffer holds
``maddpg.warmup`` rows, ``maddpg.updates_per_generation`` gradient steps. With
``train.equal_episodes`` (the default) MADDPG alone plays, besides its own exploration
episodes, as many as MRPM's population plays (2 n_p K), so MADDPG, MRPM-we and MRPM get
equal environment steps as well as equal gradient updates per generation.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from ...config import Config
from ...policies.features import ObservationFeatures
from ...rewards import variant_reward
from ..buffer import Batch
from ..maddpg import MADDPG
from ..protocol import Act, Played, episode_columns, episode_metrics
from ..returns import at_horizon, n_step_transitions


class MADDPGLearner:
    """x_PG and everything it learns with."""

    columns = episode_columns("pg", "x_PG's exploration episodes") | {
        "critic_loss": "mean critic loss over the generation's gradient steps (NaN before "
                       "maddpg.warmup)",
        "actor_loss": "mean actor loss over the generation's gradient steps that updated "
                      "the actor (NaN before maddpg.warmup)",
    }
    records = True

    def __init__(self, cfg: Config, device: torch.device, features: ObservationFeatures,
                 generator: torch.Generator, episodes: int | None = None):
        """``episodes``: x_PG's episodes per generation (default: its exploration
        episodes, and with ``train.equal_episodes`` the 2 n_p K of MRPM's population)."""
        self.cfg, self.features, self.generator = cfg, features, generator
        if episodes is None:
            episodes = cfg.maddpg.episodes_per_generation + (
                2 * cfg.de.population * cfg.train.episodes_per_team
                if cfg.train.equal_episodes else 0)
        self.fresh_episodes = episodes
        self.pg = MADDPG(cfg.scene, cfg.net, cfg.maddpg, device, generator, features)

    def episode_seeds(self, fresh: Tensor) -> Tensor:
        return fresh

    def policy(self) -> Act:
        noise = self.noise_scales()
        return lambda x, frame, state, obs: self.pg.explore(x, frame, self.generator, noise)

    def noise_scales(self) -> Tensor | float:
        """This generation's exploration stds (drawn once, before its first step)."""
        return self.pg.noise_scales(self.fresh_episodes, self.generator)

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        self.remember(played)
        metrics = episode_metrics(played.results, slice(None), "pg")
        losses, steps = self.update()
        return metrics | losses, steps

    def remember(self, played: Played) -> None:
        """Every live step of every episode of the batch into the buffer."""
        self.pg.buffer.add(self.transitions(played))

    def transitions(self, played: Played) -> Batch:
        """Every live step of every episode as buffer rows, with its hindsight-final
        reward summed over ``maddpg.n_step`` steps and the inputs the rollout computed."""
        res, settings = played.results, self.cfg.maddpg
        rec, terms = res.record, res.terms
        reward = variant_reward(terms, self.cfg.reward.variant)  # (B, K, n_def)
        live = terms.mask.any(-1)  # (B, K): steps with a running defender
        x, frames = played.stacked_inputs(self.features)  # (B, K+1, n_def, ...)
        reward, next_x, done, horizon = n_step_transitions(
            x, reward, rec.terminal, live, settings.n_step, settings.gamma)
        actions = rec.actions
        if frames is not None:  # as critics see them
            actions = self.features.commands.to_ego(actions, frames[:, :-1])
        return Batch(x[:, :-1][live], actions[live], reward[live], next_x[live], done[live],
                     terms.mask[live].float(), horizon[live],
                     None if frames is None else frames[:, :-1][live],
                     None if frames is None else at_horizon(frames, horizon)[live])

    def update(self) -> tuple[dict[str, float], int]:
        """``maddpg.updates_per_generation`` gradient steps once the buffer holds
        ``maddpg.warmup`` rows: (mean losses, steps taken)."""
        nan = {"critic_loss": math.nan, "actor_loss": math.nan}
        if len(self.pg.buffer) < max(self.cfg.maddpg.warmup, 1):
            return nan, 0
        steps = self.cfg.maddpg.updates_per_generation
        losses = self.pg.updates(steps, self.generator)
        if not losses:
            return nan, steps
        return {k: _mean([d[k] for d in losses]) for k in nan}, steps

    def next_stage(self, cfg: Config, features: ObservationFeatures) -> None:
        """x_PG and its critics for the next curriculum stage's case (``MADDPG.resized``)."""
        self.cfg, self.features = cfg, features
        self.pg = self.pg.resized(cfg.scene, cfg.net, features)

    def team(self) -> Tensor:
        """x_PG as a team vector (D,)."""
        return self.pg.actor.flat()[0]

    def candidates(self) -> Tensor:
        return self.pg.actor.flat()

    def state_dict(self) -> dict:
        return {"pg": self.pg.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.pg.load_state_dict(state["pg"])


def _mean(values: list[float]) -> float:
    """The mean of the values that are not NaN (an actor skipped by maddpg.policy_delay
    reports NaN); NaN when none is."""
    kept = [v for v in values if not math.isnan(v)]
    return sum(kept) / len(kept) if kept else math.nan
