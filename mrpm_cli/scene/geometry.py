"""Small batched vector helpers shared by the scene, rewards and scripted defenders."""

from __future__ import annotations

import torch


def unit(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """v / |v| over the last axis; the unit of a zero vector is zero."""
    n = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    return torch.where(n > eps, v / n.clamp(min=eps), torch.zeros_like(v))


def clip_norm(v: torch.Tensor, limit: torch.Tensor | float) -> torch.Tensor:
    """Scale v down to norm ``limit`` where it is longer."""
    n = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    return v * torch.clamp(limit / n.clamp(min=1e-12), max=1.0)


def swept_min_distance(p0: torch.Tensor, p1: torch.Tensor) -> torch.Tensor:
    """Minimum distance of every pair during a step of straight-line motion.

    p0, p1: (B, N, 2) positions at the start and end of the step -> (B, N, N).
    """
    r0 = p0[:, None, :, :] - p0[:, :, None, :]  # (B, N, N, 2), rho_ij at the start
    dr = (p1[:, None, :, :] - p1[:, :, None, :]) - r0
    dd = (dr * dr).sum(-1)
    s = torch.where(dd > 0, -(r0 * dr).sum(-1) / dd.clamp(min=1e-30), torch.zeros_like(dd))
    s = s.clamp(0.0, 1.0)
    return torch.linalg.vector_norm(r0 + s[..., None] * dr, dim=-1)


def nearest_index(a: torch.Tensor, b: torch.Tensor, b_valid: torch.Tensor) -> torch.Tensor:
    """For each point of a (B, P, 2), the index of the nearest valid point of b (B, Q, 2);
    -1 where b has no valid point. b_valid: (B, Q) bool."""
    d = torch.linalg.vector_norm(b[:, None] - a[:, :, None], dim=-1)  # (B, P, Q)
    d = torch.where(b_valid[:, None], d, torch.full_like(d, torch.inf))
    idx = d.argmin(-1)
    return torch.where(b_valid.any(-1, keepdim=True), idx, torch.full_like(idx, -1))
