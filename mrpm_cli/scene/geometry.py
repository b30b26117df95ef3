"""Small batched vector helpers shared by the scene, rewards and scripted defenders.

Batch-first helpers take 2-vectors on a last axis of size 2; component-first ones (prefix
``c``) take (2, ..., B) tensors, the layout of the scene's kernels."""

from __future__ import annotations

from functools import lru_cache

import torch


@lru_cache(maxsize=64)
def constant(kind: str, n: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """A small constant tensor, made once (outside inference mode, so that it serves every
    mode) instead of every step: ``countdown`` n..1, ``slots`` 0..n-1, ``off_diagonal``
    1 - I (n, n, 1), ``upper_pairs`` the (2, n(n-1)/2) index pairs i < j."""
    with torch.inference_mode(False):
        if kind == "countdown":
            return torch.arange(n, 0, -1, device=device, dtype=dtype)
        if kind == "slots":
            return torch.arange(n, device=device, dtype=dtype)
        if kind == "off_diagonal":
            return (1 - torch.eye(n, device=device, dtype=dtype))[:, :, None]
        if kind == "upper_pairs":
            return torch.triu_indices(n, n, 1, device=device)
    raise ValueError(f"unknown constant {kind!r}")


def norm2(v: torch.Tensor, keepdim: bool = False) -> torch.Tensor:
    """|v| over a last axis of size 2 (about 8x faster on the CPU than linalg.vector_norm)."""
    n = torch.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
    return n[..., None] if keepdim else n


def unit(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """v / |v| for 2-vectors (..., 2); the unit of a zero vector is zero."""
    n = norm2(v, keepdim=True)
    return torch.where(n > eps, v / n.clamp(min=eps), torch.zeros_like(v))


def clip_norm(v: torch.Tensor, limit: torch.Tensor | float) -> torch.Tensor:
    """Scale 2-vectors (..., 2) down to norm ``limit`` where they are longer."""
    return v * torch.clamp(limit / norm2(v, keepdim=True).clamp(min=1e-12), max=1.0)


# Component-first helpers for the scene's kernels: vectors are (2, ..., B) with the batch as
# the innermost axis, where torch's CPU kernels vectorise (10-30x faster than (B, ..., 2)).

def cnorm(v: torch.Tensor) -> torch.Tensor:
    """|v| of component-first vectors (2, ...) -> (...): sqrt(x x + y y), both squares in
    one op."""
    sq = v * v
    return torch.sqrt(sq[0] + sq[1])


def cunit(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """v / |v| of component-first vectors; the unit of a zero vector is zero."""
    return v * (1.0 / cnorm(v).clamp(min=eps))


def cclip_norm(v: torch.Tensor, limit: torch.Tensor | float) -> torch.Tensor:
    """Scale component-first vectors down to norm ``limit`` where they are longer."""
    return v * torch.clamp(limit / cnorm(v).clamp(min=1e-12), max=1.0)


def cpairs(p: torch.Tensor) -> torch.Tensor:
    """(2, N, B) -> (2, N, N, B) with [:, i, j] = p_j - p_i."""
    return p[:, None, :, :] - p[:, :, None, :]


def cswept_min_distance(p0: torch.Tensor, p1: torch.Tensor) -> torch.Tensor:
    """Minimum pair distance during a step of straight-line motion.

    p0, p1: (2, N, B) at the start and the end of the step -> (N, N, B), symmetric; only
    the pairs i < j are computed.
    """
    n = p0.shape[1]
    iu, ju = constant("upper_pairs", n, torch.int64, p0.device)
    r0 = p0[:, ju] - p0[:, iu]  # (2, P, B)
    dr = p1[:, ju] - p1[:, iu] - r0
    dd = dr[0] * dr[0] + dr[1] * dr[1]
    s = (-(r0[0] * dr[0] + r0[1] * dr[1]) / dd.clamp(min=1e-30)).clamp(0.0, 1.0)
    d = cnorm(r0 + s * dr)  # (P, B)
    out = torch.zeros(n, n, p0.shape[-1], dtype=p0.dtype, device=p0.device)
    out[iu, ju] = d
    out[ju, iu] = d
    return out


def first_argmin(d: torch.Tensor, dim: int) -> torch.Tensor:
    """argmin along a small axis (the first index among ties), built from ops that torch
    vectorises on the CPU; ``Tensor.argmin`` over a non-innermost axis is ~30x slower."""
    k = d.shape[dim]
    shape = [1] * d.dim()
    shape[dim] = k
    rank = constant("countdown", k, d.dtype, d.device).reshape(shape)  # k..1
    best = (d == d.amin(dim, keepdim=True)).to(d.dtype) * rank
    return (k - best.amax(dim)).to(torch.int64)


def cnearest(p_from: torch.Tensor, p_to: torch.Tensor, to_valid: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """For every point of ``p_from`` (2, P, B), the nearest valid point of ``p_to``
    (2, Q, B; ``to_valid`` (Q, B) float 0/1): its index (P, B) and distance (P, B), the
    distance ~1e30 where no point is valid."""
    d = cnorm(p_to[:, None] - p_from[:, :, None])  # (P, Q, B)
    d = d + (1 - to_valid)[None] * 1e30
    idx = first_argmin(d, 1)
    return idx, d.gather(1, idx[:, None])[:, 0]
