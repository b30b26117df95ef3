"""Intruder strategies: the paper's region attraction with evasion (Eq. 2), and random."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from .. import rng
from ..config import SceneConfig
from .geometry import clip_norm, unit

if TYPE_CHECKING:
    from .mrpe import SceneState


def proposed_accel(pos: torch.Tensor, vel: torch.Tensor, running: torch.Tensor,
                   cfg: SceneConfig, center: torch.Tensor) -> torch.Tensor:
    """Eq. 2 for every intruder. pos, vel: (B, N, 2); running: (B, N) -> (B, M, 2).

    With neighbours (running agents within d): a = g * sum_j phi_ij n_ij / |Inei_i|,
    phi_ij = -1/2 [(1 - |rho_ij|/d)^2 + min(cos(n_ij, v_ij), 0)^2]; otherwise
    a = a_max * unit(k_rho (rho_c - rho_i) - k_v v_i). Clipped to a_max.
    """
    nd = cfg.n_def
    p_i, v_i = pos[:, nd:], vel[:, nd:]  # (B, M, 2)
    rho = pos[:, None, :, :] - p_i[:, :, None, :]  # (B, M, N, 2), rho_ij = rho_j - rho_i
    v_ij = vel[:, None, :, :] - v_i[:, :, None, :]
    dist = torch.linalg.vector_norm(rho, dim=-1)  # (B, M, N)
    m = cfg.n_int
    not_self = torch.ones(m, cfg.n_agents, dtype=torch.bool, device=pos.device)
    not_self[torch.arange(m), nd + torch.arange(m)] = False
    nei = (dist <= cfg.d_nei) & running[:, None, :] & not_self  # Inei_i
    n_ij = unit(rho)
    cos = (n_ij * unit(v_ij)).sum(-1)
    phi = -0.5 * ((1 - dist / cfg.d_nei) ** 2 + torch.clamp(cos, max=0.0) ** 2)
    count = nei.sum(-1, keepdim=True)  # (B, M, 1)
    repulse = (torch.where(nei, phi, torch.zeros_like(phi))[..., None] * n_ij).sum(-2)
    evade = cfg.evasion_gain * repulse / count.clamp(min=1)
    attract = cfg.int_a_max * unit(cfg.k_rho * (center - p_i) - cfg.k_v * v_i)
    return clip_norm(torch.where(count > 0, evade, attract), cfg.int_a_max)


def random_accel(seeds: torch.Tensor, step: int, cfg: SceneConfig,
                 dtype: torch.dtype) -> torch.Tensor:
    """Gaussian accelerations, std ``random_accel_std``, clipped to a_max: (B, M, 2)."""
    z = rng.normal(seeds, step, (cfg.n_int, 2), dtype)
    return clip_norm(cfg.random_accel_std * z, cfg.int_a_max)


def intruder_accel(state: "SceneState", cfg: SceneConfig, center: torch.Tensor,
                   step: int) -> torch.Tensor:
    """The configured strategy's accelerations for step ``step``: (B, M, 2)."""
    if cfg.intruders == "random":
        return random_accel(state.seeds, step, cfg, state.pos.dtype)
    return proposed_accel(state.pos, state.vel, state.running, cfg, center)
