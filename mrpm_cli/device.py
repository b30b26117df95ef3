"""Device and thread handling, in one place."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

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


def batch_workers(device: torch.device) -> int:
    """Batches of independent episodes to play at once: on the CPU one per torch thread,
    each batch on one thread (most of a scene step's ops are too small for torch to split
    them over cores, so one batch per core scales where one batch over all cores does not;
    each batch also gets the one-thread arithmetic that the committed runs were evaluated
    with); on a GPU one."""
    return torch.get_num_threads() if device.type == "cpu" else 1


@contextmanager
def one_thread_each(workers: int) -> Iterator[None]:
    """torch's intra-op threads set to one while ``workers`` > 1 batches play side by side,
    restored afterwards."""
    threads = torch.get_num_threads()
    if workers > 1:
        torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def arithmetic_platform(device: torch.device) -> str:
    """What decides float rounding, recorded beside every evaluation: torch's version and
    the CPU kernels it picked (or the GPU). Counts are bit-exact only on the same platform;
    elsewhere a few close episodes in 10^5 can flip (results/README.md)."""
    if device.type == "cuda":
        where = f"cuda {torch.cuda.get_device_name(device)}"
    else:
        where = f"cpu {torch.backends.cpu.get_cpu_capability()}"
    return f"torch {torch.__version__}, {where}"
