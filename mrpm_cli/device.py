"""Device and thread handling, in one place."""

from __future__ import annotations

import torch

from .errors import ConfigError, echo

MAX_THREADS = 1024


def resolve_device(name: str | None = None) -> torch.device:
    """``cpu``, ``cuda``, ``cuda:1`` or ``auto`` (cuda when available) -> a usable device."""
    name = (name or "cpu").strip().lower()
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, ValueError, OverflowError):
        raise ConfigError(f"unknown device '{echo(name)}' (use cpu, cuda, cuda:N or auto)") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda was asked for but torch sees no CUDA device here")
    if device.type not in ("cpu", "cuda"):
        raise ConfigError(f"unsupported device '{echo(name)}' (use cpu, cuda, cuda:N or auto)")
    return device


def set_threads(threads: int | None) -> int:
    """Pin torch's intra-op threads (parallel jobs must split the cores); returns the count."""
    if threads is not None:
        if not 1 <= threads <= MAX_THREADS:
            raise ConfigError(f"--threads must be in 1..{MAX_THREADS}, not {echo(threads)}")
        torch.set_num_threads(threads)
    return torch.get_num_threads()


def arithmetic_platform(device: torch.device) -> str:
    """What decides float rounding, recorded beside every evaluation: torch's version and
    the CPU kernels it picked (or the GPU). Counts are bit-exact only on the same platform;
    elsewhere a few close episodes in 10^5 can flip (results/README.md)."""
    if device.type == "cuda":
        where = f"cuda {torch.cuda.get_device_name(device)}"
    else:
        where = f"cpu {torch.backends.cpu.get_cpu_capability()}"
    return f"torch {torch.__version__}, {where}"
