"""Device and thread handling, in one place."""

from __future__ import annotations

import torch

from .config import ConfigError


def resolve_device(name: str | None = None) -> torch.device:
    """``cpu``, ``cuda``, ``cuda:1`` or ``auto`` (cuda when available) -> a usable device."""
    name = (name or "cpu").strip().lower()
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ConfigError(f"unknown device '{name}' (use cpu, cuda, cuda:N or auto)") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda was asked for but torch sees no CUDA device here")
    if device.type not in ("cpu", "cuda"):
        raise ConfigError(f"unsupported device '{name}' (use cpu, cuda, cuda:N or auto)")
    return device


def set_threads(threads: int | None) -> int:
    """Pin torch's intra-op threads (parallel jobs must split the cores); returns the count."""
    if threads is not None:
        if threads < 1:
            raise ConfigError("--threads must be at least 1")
        torch.set_num_threads(threads)
    return torch.get_num_threads()
