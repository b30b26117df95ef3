"""``lookahead``: the scene's ceiling, a scripted team that plans with the scene itself.

It holds an ordered set of ``assign`` variants (settings over the case's ``assign``). At
the first step of its episodes (and every ``replan_every`` steps if that is > 0) it copies
the batch's state, plays the variants forward in the scene to the episodes' end, and flies
the first variant, in the set's order, that wins (none wins: the first). Each variant is
played only on the episodes the earlier ones lose, all of them in one batch. At a re-plan
the variant it is flying is tried first, so on every episode it does at least as well as
each of its variants.

It knows the intruders' policy and plays their future in simulation: a ceiling to read the
learned teams against, not a defender one could field. With ``random`` intruders the
simulated copies play other seeds, so they never see the episode's own future noise.

``label`` gives its decision at any batch of states (from any policy's rollout): per
defender the intruder it goes for, the hold radius of its mode (0: pursue) and the
acceleration, a teacher for learners.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Sequence

import torch

from ..config import RewardConfig, SceneConfig
from ..scene.mrpe import MRPE, SceneState, select_episodes
from ..scene.rollout import play
from .assign import Assign, Decision
from .defenders import Scripted, recall
from .teachers import refuse_in_learned_play

__all__ = ["Label", "Lookahead", "simulation_seeds"]


def simulation_seeds(seeds: torch.Tensor) -> torch.Tensor:
    """The seeds the simulated copies of episodes play: the sign bit flipped, a space no
    real episode uses (their seeds are >= 0, rng.py), so a copy's random draws (random
    intruders) are independent of its episode's."""
    return seeds ^ torch.iinfo(torch.int64).min


@dataclass(frozen=True)
class Label:
    """``lookahead``'s decision at a batch of states: ``variant`` (B,) the variant it
    chose, ``wins`` (B,) whether that variant won in simulation, and that variant's
    ``decision`` there (target, hold radius, acceleration per defender)."""

    variant: torch.Tensor
    wins: torch.Tensor
    decision: Decision


def _grouped(choice: torch.Tensor, state: SceneState, fn: Callable) -> list[torch.Tensor]:
    """``fn(v, part)`` for each value v of ``choice`` (B,) on its episodes ``part`` (a
    SceneState), its tensors (rows, ...) put back in the batch's order."""
    out: list[torch.Tensor] | None = None
    b = choice.shape[0]
    for v in choice.unique().tolist():
        rows = (choice == v).nonzero()[:, 0]
        part = state if rows.shape[0] == b else select_episodes(state, rows)
        values = fn(v, part, rows)
        if out is None:
            out = [x.new_zeros((b,) + x.shape[1:]) for x in values]
        for o, x in zip(out, values):
            o[rows] = x
    return out


class _Team:
    """Assign variants flown per episode: episode seed -> the variant it flies."""

    def __init__(self, variants: Sequence[Assign], seeds: torch.Tensor, choice: torch.Tensor):
        self.variants, self.seeds, self.choice = variants, seeds, choice

    def __call__(self, state, obs):
        choice = recall(self.seeds, self.choice, state.seeds, 0)
        return _grouped(choice, state, lambda v, part, rows: (self.variants[v](part, None),))[0]


class Lookahead(Scripted):
    """The first winning variant of an ordered set of ``assign`` variants, found by playing
    them forward in the scene (module docstring)."""

    def __init__(self, scene_cfg: SceneConfig, variants: Sequence[dict] = ({},),
                 replan_every: int = 0, assign: dict | None = None):
        super().__init__(scene_cfg)
        if not variants:
            raise ValueError("lookahead: the variant set is empty")
        if replan_every < 0:
            raise ValueError("lookahead: replan_every must not be negative")
        self.settings = [{**(assign or {}), **v} for v in variants]
        self.variants = [Assign(scene_cfg, **s) for s in self.settings]
        self.replan_every = int(replan_every)
        self._envs: dict = {}
        self._memory = None  # (seeds, step, choice) of the last call
        self.last_choice = None  # diagnostics: the variant each episode flew last step

    def __call__(self, state, obs):
        b = state.seeds.shape[0]
        mem = self._memory
        current = torch.full((b,), -1, dtype=torch.long, device=state.seeds.device)
        if mem is not None and mem[1] + 1 == state.step:
            current = recall(mem[0], mem[2], state.seeds, -1)
        replan = self.replan_every > 0 and state.step > 0 and state.step % self.replan_every == 0
        need = torch.ones_like(current, dtype=torch.bool) if replan else current < 0
        choice = current
        if bool(need.any()):
            rows = need.nonzero()[:, 0]
            part = state if rows.shape[0] == b else select_episodes(state, rows)
            picked, _ = self._plan(part, self.variants, current[rows])
            choice = current.clone()
            choice[rows] = picked
        self._memory = (state.seeds, state.step, choice)
        self.last_choice = choice
        return _Team(self.variants, state.seeds, choice)(state, obs)

    def label(self, state: SceneState) -> Label:
        """The decision per defender at these states (any step, any policy's rollout): the
        variant that wins in simulation from here, played from here as from a fresh start
        (no memory of earlier steps), and its decision at this step."""
        refuse_in_learned_play("lookahead")
        fresh = [Assign(self.cfg, **s) for s in self.settings]
        choice, wins = self._plan(state, fresh, torch.full_like(state.seeds, -1))
        target, hold, accel = _grouped(choice, state, lambda v, part, rows: _fields(
            Assign(self.cfg, **self.settings[v]).decide(part)))
        return Label(variant=choice, wins=wins,
                     decision=Decision(target=target, hold_radius=hold, accel=accel))

    def _env(self, like: torch.Tensor) -> MRPE:
        key = (like.device, like.dtype)
        if key not in self._envs:
            self._envs[key] = MRPE(self.cfg, like.device, dtype=like.dtype)
        return self._envs[key]

    def _plan(self, state: SceneState, variants: Sequence[Assign], current: torch.Tensor
              ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per episode the first variant that wins in simulation from ``state``, in the order
        the flown variant ``current`` first (where >= 0), then the set's; and whether it won.
        None wins: ``current``, else the first."""
        env = self._env(state.pos)
        b, n = state.seeds.shape[0], len(variants)
        sim_state = replace(state, seeds=simulation_seeds(state.seeds))
        obs = state.pos.new_zeros(b, self.nd, 1)  # scripted policies read the state only
        has = current >= 0
        choice = torch.where(has, current, torch.zeros_like(current))
        undecided = torch.ones_like(has)
        for r in range(n):
            rows = undecided.nonzero()[:, 0]
            if rows.shape[0] == 0:
                break
            if r == 0:
                cand = choice[rows]
            else:  # the (r-1)-th of the set's variants other than the flown one
                idx = torch.full_like(rows, r - 1)
                flown = current[rows]
                cand = torch.where(has[rows], idx + (idx >= flown).long(), idx + 1)
            # each round's copies continue from the flown variants' memory of this step
            twins = [v.simulation_copy(simulation_seeds) for v in variants]
            start = select_episodes(sim_state, rows) if rows.shape[0] < b else sim_state
            team = _Team(twins, start.seeds, cand)
            won = play(env, team, None, RewardConfig(), compact=True,
                       start=(start, obs[rows])).success
            choice[rows[won]] = cand[won]
            undecided[rows[won]] = False
        return choice, ~undecided


def _fields(d: Decision) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    return d.target, d.hold_radius, d.accel

