"""Intruder strategies: the paper's region attraction with evasion (Eq. 2), and random.

Kernels take component-first, batch-last tensors: positions (2, N, B), flags (N, B).
"""

from __future__ import annotations

import torch

from .. import rng
from ..config import SceneConfig
from .geometry import cclip_norm, cnorm, cunit


def proposed_accel(pos: torch.Tensor, vel: torch.Tensor, running: torch.Tensor,
                   cfg: SceneConfig, center: torch.Tensor, not_self: torch.Tensor
                   ) -> torch.Tensor:
    """Eq. 2 for every intruder. pos, vel: (2, N, B); running: (N, B) float -> (2, M, B).

    With neighbours (running agents within d): a = g * sum_j phi_ij n_ij / |Inei_i|,
    phi_ij = -1/2 [(1 - |rho_ij|/d)^2 + min(cos(n_ij, v_ij), 0)^2]; otherwise
    a = a_max * unit(k_rho (rho_c - rho_i) - k_v v_i). Clipped to a_max.
    ``not_self``: (M, N, 1) float, 0 where j is intruder i itself.
    """
    nd = cfg.n_def
    p_i, v_i = pos[:, nd:], vel[:, nd:]  # (2, M, B)
    rho = pos[:, None] - p_i[:, :, None]  # (2, M, N, B), rho_ij = rho_j - rho_i
    v_ij = vel[:, None] - v_i[:, :, None]
    dist = cnorm(rho)  # (M, N, B)
    nei = (dist <= cfg.d_nei).to(pos.dtype) * running[None] * not_self  # Inei_i, 0/1
    # cos of the angle between n_ij and v_ij; 0 when either is the zero vector
    cos = (rho[0] * v_ij[0] + rho[1] * v_ij[1]) / (dist * cnorm(v_ij)).clamp(min=1e-12)
    phi = -0.5 * ((1 - dist / cfg.d_nei) ** 2 + cos.clamp(max=0.0) ** 2)
    count = nei.sum(1)  # (M, B)
    weight = nei * phi / dist.clamp(min=1e-12)  # phi_ij n_ij = weight * rho_ij
    evade = (weight * rho).sum(2) * (cfg.evasion_gain / count.clamp(min=1))
    attract = cfg.int_a_max * cunit(cfg.k_rho * (center - p_i) - cfg.k_v * v_i)
    has = (count > 0).to(pos.dtype)
    return cclip_norm(has * evade + (1 - has) * attract, cfg.int_a_max)


def random_accel(seeds: torch.Tensor, step: int, cfg: SceneConfig,
                 dtype: torch.dtype) -> torch.Tensor:
    """Gaussian accelerations, std ``random_accel_std``, clipped to a_max: (2, M, B)."""
    z = rng.normal(seeds, step, (cfg.n_int, 2), dtype).permute(2, 1, 0)
    return cclip_norm(cfg.random_accel_std * z, cfg.int_a_max)
