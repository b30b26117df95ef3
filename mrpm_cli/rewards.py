"""Defender rewards (SPEC §2, Eqs. 12-15) and the four variants of MRPM-II.

Per step the rollout records the usual reward r_usu (Eq. 13) and the sharp event values
S_v of SPEC §2 (a)-(c); at the episode's end (d) is added and ``episode_terms`` turns the
whole episode into r_usu, r_cha (Eq. 14) and the hindsight ramp r_rev (Eq. 15). A variant
is a named sum of those terms.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from .config import RewardConfig, SceneConfig
from .scene.geometry import cnearest, cnorm, constant

# variant -> the terms it adds up; "sharp" is S_v at the event's own step (MRPM-u).
VARIANTS: dict[str, tuple[str, ...]] = {
    "full": ("usual", "change", "revised"),
    "u": ("usual", "sharp"),
    "ur": ("usual", "revised"),
    "uc": ("usual", "change"),
}


class RewardTerms(NamedTuple):
    """Every term for a batch of whole episodes, each (B, K, n_def); zero where masked."""

    usual: torch.Tensor
    change: torch.Tensor
    revised: torch.Tensor
    sharp: torch.Tensor
    mask: torch.Tensor  # bool: the defender was running at the start of the step


def usual_reward(pos: torch.Tensor, running: torch.Tensor, arrived: torch.Tensor,
                 scene: SceneConfig, reward: RewardConfig, center: torch.Tensor) -> torch.Tensor:
    """Eq. 13 at one state for every defender: (B, N, 2), (B, N), (B, M) -> (B, n_def).

    -k_a|rho_i,i~| + k_a|rho_i~,c| + (1/M) sum_j D_j - sum_{j in nei_i} (1 - |rho_ij|/d)^2,
    distances over b_c; D_j = |rho_j,c| (running), 1 (damaged), 0 (arrived); i~ the
    nearest running intruder (both i~ terms 0 when none runs).
    """
    nd, bc, dt = scene.n_def, scene.arena, pos.dtype
    p = pos.permute(2, 1, 0)  # (2, N, B): the scene's batch-last storage, no copy
    run = running.T.to(dt)  # (N, B)
    int_run = run[nd:]
    to_center = cnorm(p[:, nd:] - center[:, None, None]) / bc  # (M, B)
    near_j, near_d = cnearest(p[:, :nd], p[:, nd:], int_run)  # i~ of every defender
    near_d = near_d / bc
    near_c = to_center.gather(0, near_j)  # (n_def, B)
    has = int_run.amax(0)  # (B,) 1 if any intruder runs
    pursue = has * reward.k_alpha * (near_c - near_d)
    damaged = (1 - int_run) * (~arrived.T).to(dt)
    region = (int_run * to_center + damaged).mean(0)  # (B,)
    d_dd = cnorm(p[:, None, :nd] - p[:, :nd, None])  # (n_def, n_def, B)
    close = run[None, :nd] * constant("off_diagonal", nd, dt, pos.device) * (d_dd <= scene.d_nei).to(dt)
    crowd = (close * (1 - d_dd / scene.d_nei) ** 2).sum(1)  # (n_def, B)
    return (pursue + region - crowd).T


def step_sharp_values(nearest: torch.Tensor, intercepted_by: torch.Tensor,
                      arrived: torch.Tensor, def_damaged: torch.Tensor, step: int,
                      scene: SceneConfig, reward: RewardConfig,
                      dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """S_v (a)-(c) of one step for every defender: (B, n_def) in ``dtype``. ``nearest`` is
    i~ at the start of the step (-1: none); T_e = step * dt."""
    t_e = step * scene.dt
    m = scene.n_int
    # batch-last (the scene's storage; torch vectorises over the innermost batch axis)
    near = nearest.T[:, None, :]  # (n_def, 1, B)
    is_near = constant("slots", m, torch.int64, nearest.device)[None, :, None] == near  # (n_def, M, B)
    arr = arrived.T[None]  # (1, M, B)
    n_near = (arr & is_near).sum(1)
    n_other = arr.sum(1) - n_near
    near_hit = (is_near & (intercepted_by.T >= 0)[None]).any(1)
    value = (n_near.to(dtype) * reward.sv_arrive_nearest
             + n_other.to(dtype) * (reward.sv_arrive_other / m)
             + near_hit.to(dtype) * reward.sv_intercept
             + def_damaged.T.to(dtype) * reward.sv_damaged)
    return (t_e * value).T


def end_sharp_values(success: torch.Tensor, def_running: torch.Tensor,
                     completion_time: torch.Tensor, reward: RewardConfig) -> torch.Tensor:
    """S_v (d) for every defender alive at the end: +sv_end T_c on success, else -sv_end T_c."""
    sign = success.to(completion_time.dtype) * 2 - 1
    return (sign * reward.sv_end * completion_time)[:, None] * def_running


def revised_ramp(sharp: torch.Tensor) -> torch.Tensor:
    """Eq. 15 in hindsight: (B, K, n_def) event values at their steps -> the ramp.

    An event at step n adds S * 2 dt^2 k / (T_e (T_e + dt)) = 2 k S / (n (n + 1)) to steps
    k = 1..n, which sums to S; so r_rev[k] = 2k * sum_{n >= k} S[n] / (n (n + 1)).
    """
    k = torch.arange(1, sharp.shape[1] + 1, device=sharp.device, dtype=sharp.dtype)[:, None]
    w = sharp / (k * (k + 1))
    tail = w.flip(1).cumsum(1).flip(1)
    return 2 * k * tail


def episode_terms(usual: torch.Tensor, sharp: torch.Tensor, mask: torch.Tensor) -> RewardTerms:
    """All terms of whole episodes. usual, sharp: (B, K, n_def) per step (sharp including the
    end event at the last step); mask: (B, K, n_def) bool."""
    usual = usual * mask
    sharp = sharp * mask
    change = torch.zeros_like(usual)
    change[:, 1:] = (usual[:, 1:] - usual[:, :-1]) * mask[:, 1:]  # Eq. 14; 0 at the first step
    revised = revised_ramp(sharp) * mask
    return RewardTerms(usual=usual, change=change, revised=revised, sharp=sharp, mask=mask)


def variant_reward(terms: RewardTerms, variant: str) -> torch.Tensor:
    """The reward that ``variant`` trains on: (B, K, n_def)."""
    parts = VARIANTS[variant]
    total = getattr(terms, parts[0])
    for name in parts[1:]:
        total = total + getattr(terms, name)
    return total


def team_reward(terms: RewardTerms, variant: str = "full") -> torch.Tensor:
    """R_T (Eq. 16): the defenders' rewards summed over the episode: (B,)."""
    return variant_reward(terms, variant).sum(dim=(1, 2))
