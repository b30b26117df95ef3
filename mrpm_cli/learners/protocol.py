"""The learner protocol: what a method implements to be trained by the generation loop
(``trainer.Trainer``), and what the loop hands it.

One generation of the loop: it draws ``fresh_episodes`` fresh episode seeds, asks the
learner where they go (``episode_seeds``), takes the learner's ``policy()`` for the
generation and plays every episode in one scene batch, computing each step's network
inputs once (``StepInputs``, recorded for ``learn``). Then ``learn`` gets the played
generation (``Played``) and returns its metrics and the gradient steps it took. The loop
keeps the seeds, the counters, the tests, x* (from the learner's ``candidates``) and the
checkpoint envelope, whose learner part is the learner's ``state_dict``.

A learner is made as ``Learner(cfg, device, features, generator)``: it gets the run's
``ObservationFeatures`` and its one ``torch.Generator``, from which it draws every random
number, so a run repeats bit for bit and resumes so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar, Protocol

import torch
from torch import Tensor

from ..config import Config
from ..policies.features import ObservationFeatures
from ..scene.rollout import EpisodeResults

# the learner's actions for a batch: (network inputs (B, n_def, F), ego frame (B, n_def,
# fd) or None, the scene state, the observations (B, n_def, obs_dim)) -> world-frame
# actions (B, n_def, 5). The state is for a plan-level action's fixed controller and its
# teacher's labels (``methods/dagger.py``); the actors themselves see only the inputs.
Act = Callable[[Tensor, "Tensor | None", object, Tensor], Tensor]


@dataclass(frozen=True)
class StepInputs:
    """The network inputs of one scene step of the whole batch, computed once in the
    rollout: ``inputs`` (B, n_def, F) and the ego ``frame`` (B, n_def, fd) or None."""

    inputs: Tensor
    frame: Tensor | None


@dataclass(frozen=True)
class Played:
    """One generation as the loop played it: its index (0-based), the episodes'
    results (with every step recorded when the learner ``records``), the inputs of every
    step played, and the environment steps of the run so far, this generation's included."""

    generation: int
    results: EpisodeResults
    steps: list[StepInputs]
    env_steps: int

    def stacked_inputs(self, features: ObservationFeatures) -> tuple[Tensor, Tensor | None]:
        """The inputs and frames of every step and of the final observation, stacked:
        (B, K+1, n_def, F) and (B, K+1, n_def, fd) or None."""
        last = features.inputs(self.results.record.obs[:, -1])
        x = torch.stack([s.inputs for s in self.steps] + [last[0]], 1)
        if last[1] is None:
            return x, None
        return x, torch.stack([s.frame for s in self.steps] + [last[1]], 1)


class Learner(Protocol):
    """A method's learner state and its part of a generation."""

    # metric column -> what it holds; the row of every generation has exactly these keys
    # besides the loop's (``trainer.CORE_COLUMNS``)
    columns: ClassVar[dict[str, str]]
    records: bool  # whether ``learn`` reads the recorded steps (``results.record``)
    fresh_episodes: int  # fresh episode seeds per generation

    def __init__(self, cfg: Config, device: torch.device, features: ObservationFeatures,
                 generator: torch.Generator) -> None: ...

    def episode_seeds(self, fresh: Tensor) -> Tensor:
        """The generation's ``fresh_episodes`` fresh seeds -> the seeds of every episode
        of its scene batch (e.g. each twice, for DE's parents and trials)."""

    def policy(self) -> Act:
        """This generation's actions (any per-generation draw, such as exploration noise
        scales, happens here, before the first step)."""

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        """Learn from the generation: (its metrics, ``columns``' keys; gradient steps)."""

    def candidates(self) -> Tensor:
        """Teams (C, D) that the next test may make x*."""

    def next_stage(self, cfg: Config, features: ObservationFeatures) -> None:
        """Carry the learner over to the next ``train.curriculum`` stage, whose case's
        config and network inputs these are (``curriculum.py``; learners on the entity
        encoder only: dagger's plan-level actors need the MLP encoder, so never get here)."""

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def episode_metrics(results: EpisodeResults, rows: slice, prefix: str) -> dict[str, float | Tensor]:
    """Means over the episodes ``rows`` of a batch, as ``<prefix>_fitness`` (F_T),
    ``_reward_full`` (R_T, full reward), ``_reward`` (R_T, the configured variant),
    ``_success_rate`` and ``_member_fitness`` (F_m per defender slot, (n_def,))."""
    return {f"{prefix}_fitness": float(results.team_fitness[rows].mean()),
            f"{prefix}_reward_full": float(results.team_reward_full[rows].mean()),
            f"{prefix}_reward": float(results.team_reward[rows].mean()),
            f"{prefix}_success_rate": float(results.success[rows].float().mean()),
            f"{prefix}_member_fitness": results.member_fitness[rows].mean(0).cpu()}


def episode_columns(prefix: str, whose: str) -> dict[str, str]:
    """``columns`` of ``episode_metrics(..., prefix)``; ``whose``: whose episodes."""
    return {f"{prefix}_fitness": f"mean team fitness F_T of {whose}",
            f"{prefix}_reward_full": f"mean team reward R_T of {whose}, full reward",
            f"{prefix}_reward": f"mean team reward R_T of {whose}, the configured variant",
            f"{prefix}_success_rate": f"success rate of {whose}",
            f"{prefix}_member_fitness": f"per defender slot, mean member fitness F_m of {whose}"}
