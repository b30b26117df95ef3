"""Elite selection (SPEC §4 steps 5-6, paper Fig. 2 operators 5-6).

Given the population's fitness from this generation's episodes, rank the teams by team
fitness F_T; build the elite team x_e whose slot i is the actor with the best member
fitness F_m in slot i across the population (``Max_i``); x_e replaces the second-worst
team (x_{-2}) and the MADDPG team x_PG replaces the worst (x_{-1}). MRPM-we skips x_e.

Ties are broken towards the lower team index, deterministically: ``argmax`` over F_m
takes the first best team, and the ranking is a stable ascending sort of F_T, so among
teams of equal F_T the lower index counts as worse and is the one replaced.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

__all__ = ["EliteChoice", "replace_weakest", "select_elites"]

Tensor = torch.Tensor


class EliteChoice(NamedTuple):
    """``best_per_slot`` (n_def,) long: team whose slot-i actor goes into x_e;
    ``worst`` and ``second_worst``: team indices by F_T (replaced by x_PG and x_e)."""

    best_per_slot: Tensor
    worst: int
    second_worst: int


def select_elites(member_fit: Tensor, team_fit: Tensor) -> EliteChoice:
    """member_fit (P, n_def) F_m per team and slot, team_fit (P,) F_T -> ``EliteChoice``."""
    P = team_fit.shape[0]
    if team_fit.dim() != 1 or member_fit.dim() != 2 or member_fit.shape[0] != P:
        raise ValueError(f"expected member_fit (P, n_def) and team_fit (P,), got "
                         f"{tuple(member_fit.shape)} and {tuple(team_fit.shape)}")
    if P < 2:
        raise ValueError("elite selection needs at least 2 teams")
    best = member_fit.argmax(dim=0)  # (n_def,) Max_i: best F_m per slot
    order = torch.sort(team_fit, stable=True).indices  # ascending F_T
    return EliteChoice(best, int(order[0]), int(order[1]))


def replace_weakest(pop: Tensor, choice: EliteChoice, x_e: Tensor | None,
                    x_pg: Tensor | None) -> Tensor:
    """A copy of ``pop`` (P, D) with x_e (D,) at ``second_worst`` and x_PG (D,) at ``worst``
    (either may be None to skip it). Compose x_e from ``pop`` *before* calling this, e.g.
    ``compose_flat(pop, n_def, choice.best_per_slot)``, since its donors may be replaced."""
    out = pop.clone()
    if x_e is not None:
        out[choice.second_worst] = x_e
    if x_pg is not None:
        out[choice.worst] = x_pg
    return out
