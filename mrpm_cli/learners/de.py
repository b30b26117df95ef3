"""Differential evolution over flat team vectors (Eqs. 6-8), as ask / tell.

Stateless functions over a population ``pop`` (P, D) of teams (``TeamActors.flat()``),
with the settings in a frozen ``DEParams`` and every random draw from an explicit
``torch.Generator`` (draws happen on the generator's device and are then moved to the
population's, so a CPU generator gives the same trials on CPU and CUDA). One generation:

    trial = ask(pop, gen, params)            # Eqs. 7-8, DE/rand/1/bin
    fit, trial_fit = <evaluate both on fresh episodes>
    pop, fit = tell(pop, fit, trial, trial_fit)   # one-to-one greedy selection

Noisy fitness. F_T of a team is a random variable (episode seeds; K = 1 episode in the
paper). SPEC §4 requires that every selection compares fitness measured on *fresh*
episodes: the parent's fitness is re-measured each generation, never carried over from
the generation in which it was accepted (a parent kept on one lucky episode would
otherwise survive for ever). That is why ``tell`` takes both fitness arrays from the
caller and keeps no state: the caller evaluates parents and trials each generation, and
the ``new_fit`` that ``tell`` returns is for logging only, not for the next comparison.
Playing parent i and trial i on the same episode seeds (common random numbers) makes
the paired comparison less noisy without making it stale.

Ties (``trial_fit == fit``) keep the trial, as in Storn & Price's DE: F_T has wide
plateaus (whole numbers of interceptions × 10^4), and accepting equal trials lets the
population drift across them instead of freezing.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ..config import DEConfig

__all__ = ["DEParams", "accept", "ask", "draw_donors", "init_population", "tell"]

Tensor = torch.Tensor


@dataclass(frozen=True)
class DEParams:
    """DE/rand/1/bin settings: scaling factor F_s (Eq. 7), crossover probability C_r (Eq. 8)."""

    f_s: float = 0.48
    c_r: float = 0.25

    @classmethod
    def from_config(cls, cfg: DEConfig) -> "DEParams":
        return cls(f_s=cfg.f_s, c_r=cfg.c_r)


def _rand(shape: tuple[int, ...], gen: torch.Generator, device: torch.device,
          dtype: torch.dtype = torch.float32) -> Tensor:
    return torch.rand(shape, generator=gen, device=gen.device, dtype=dtype).to(device)


def init_population(n: int, lower: Tensor, upper: Tensor, gen: torch.Generator) -> Tensor:
    """Eq. 6: x_ij = x_j^L + rand(0, 1) (x_j^U - x_j^L); bounds (D,) -> population (n, D).
    (MRPM initialises teams as freshly initialised networks instead; this is for DE alone.)"""
    u = _rand((n, lower.shape[-1]), gen, lower.device, lower.dtype)
    return lower + u * (upper - lower)


def draw_donors(P: int, gen: torch.Generator, device: torch.device | str = "cpu") -> Tensor:
    """(P, 3) donor indices r1, r2, r3 per individual, distinct and all != i.

    Row i is the first three of a random permutation of the other P - 1 indices (argsort of
    uniform keys with key i set to +inf), so each ordered triple is equally likely.
    """
    if P < 4:
        raise ValueError(f"DE/rand/1 needs a population of at least 4, got {P}")
    keys = torch.rand((P, P), generator=gen, device=gen.device)
    keys.fill_diagonal_(float("inf"))  # the target itself is never a donor
    return keys.argsort(dim=1)[:, :3].to(device)


def ask(pop: Tensor, gen: torch.Generator, params: DEParams = DEParams()) -> Tensor:
    """Trials (P, D) for a population (P, D) by DE/rand/1/bin.

    Mutation (Eq. 7): v_i = x_r3 + F_s (x_r2 - x_r1), r1, r2, r3, i distinct.
    Crossover (Eq. 8): u_ij = v_ij if rand_ij <= C_r or j = j_rand(i), else x_ij; j_rand(i)
    uniform in [0, D) forces at least one element of the mutant into each trial.
    """
    P, D = pop.shape
    r = draw_donors(P, gen, pop.device)  # (P, 3)
    mutant = pop[r[:, 2]] + params.f_s * (pop[r[:, 1]] - pop[r[:, 0]])  # Eq. 7
    cross = _rand((P, D), gen, pop.device) <= params.c_r  # (P, D), Eq. 8
    j_rand = torch.randint(0, D, (P,), generator=gen, device=gen.device).to(pop.device)
    cross[torch.arange(P, device=pop.device), j_rand] = True  # Eq. 8: j = j_rand
    return torch.where(cross, mutant, pop)


def accept(fit: Tensor, trial_fit: Tensor) -> Tensor:
    """(P,) bool: trial i replaces parent i (maximising; ties keep the trial)."""
    if fit.shape != trial_fit.shape:
        raise ValueError(f"fitness shapes differ: {tuple(fit.shape)} vs {tuple(trial_fit.shape)}")
    return trial_fit >= fit


def tell(pop: Tensor, fit: Tensor, trial: Tensor, trial_fit: Tensor) -> tuple[Tensor, Tensor]:
    """One-to-one greedy selection: (new_pop (P, D), new_fit (P,)).

    ``fit`` and ``trial_fit`` must both come from this generation's fresh episodes (see the
    module docstring); ``new_fit`` is the fitness of each survivor on those episodes.
    """
    take = accept(fit, trial_fit)  # (P,)
    new_pop = torch.where(take[:, None], trial, pop)
    return new_pop, torch.where(take, trial_fit, fit)
