"""Counter-based random numbers keyed by each episode's own seed.

Every random draw of the scene is a hash of (episode seed, stream, index), so an episode
plays the same whether it runs alone or inside a batch of any size, on any device.
The hash is Chris Wellons' ``lowbias32`` on 32-bit values held in int64 tensors.
"""

from __future__ import annotations

import torch

_MASK = 0xFFFFFFFF


def _mix(x: torch.Tensor) -> torch.Tensor:
    """lowbias32 on int64 tensors holding values in [0, 2^32)."""
    x = x ^ (x >> 16)
    x = (x * 0x7FEB352D) & _MASK
    x = x ^ (x >> 15)
    x = (x * 0x846CA68B) & _MASK
    return x ^ (x >> 16)


def _key(seeds: torch.Tensor, stream: int) -> torch.Tensor:
    """(B,) int64 seeds -> (B,) 32-bit keys, distinct per (seed, stream)."""
    lo = seeds & _MASK
    hi = (seeds >> 32) & _MASK
    k = _mix(lo ^ _mix(hi ^ 0x9E3779B9))
    return _mix(k ^ _mix(torch.full_like(k, stream & _MASK) ^ 0x85EBCA6B))


def uniform(seeds: torch.Tensor, stream: int, shape: tuple[int, ...],
            dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """(B, *shape) uniforms in [0, 1), element e of episode b a function of (seeds[b], stream, e)."""
    n = 1
    for s in shape:
        n *= s
    key = _key(seeds.to(torch.int64), stream)  # (B,)
    idx = torch.arange(n, device=seeds.device, dtype=torch.int64)
    h = _mix(key[:, None] ^ _mix(idx[None, :] * 0x2545F491 & _MASK))  # (B, n)
    u = (h >> 8).to(torch.float64) * (1.0 / (1 << 24))
    return u.to(dtype).reshape(seeds.shape[0], *shape)


def normal(seeds: torch.Tensor, stream: int, shape: tuple[int, ...],
           dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """(B, *shape) standard normals by Box-Muller on two uniform streams."""
    u1 = uniform(seeds, 2 * stream + 1, shape, torch.float64)
    u2 = uniform(seeds, 2 * stream + 2, shape, torch.float64)
    z = torch.sqrt(-2.0 * torch.log1p(-u1)) * torch.cos(2 * torch.pi * u2)
    return z.to(dtype)


def episode_seeds(base: int, count: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """Seeds base, base+1, ..., one per episode."""
    return torch.arange(base, base + count, dtype=torch.int64, device=device)


# Episode seeds are int64: the high 32 bits name the seed space, the low 32 bits count
# episodes. Training with run seed s plays episodes s<<32 | e; evaluation with seed s plays
# (EVAL_SPACE + s)<<32 | e, so no evaluation episode is ever a training episode.
EVAL_SPACE = 1 << 30


def train_seeds(seed: int, start: int, count: int, device: torch.device | str = "cpu"
                ) -> torch.Tensor:
    """Seeds of training episodes start..start+count-1 of run seed ``seed``."""
    return episode_seeds((seed << 32) + start, count, device)


def eval_seeds(seed: int, start: int, count: int, device: torch.device | str = "cpu"
               ) -> torch.Tensor:
    """Seeds of evaluation episodes start..start+count-1 for evaluation seed ``seed``."""
    return episode_seeds(((EVAL_SPACE + seed) << 32) + start, count, device)
