"""Checkpoints: written to a temporary name and renamed, the newest few kept."""

from __future__ import annotations

import pickle
import re
import zipfile
from pathlib import Path

import torch

from ..config import ConfigError
from ..paths import save_torch

_NAME = re.compile(r"^gen-(\d{9})\.pt$")


class CheckpointError(ConfigError):
    """A checkpoint that cannot be read (the message is one line for stderr)."""


def checkpoint_dir(run_dir: Path) -> Path:
    return run_dir / "checkpoints"


def save_checkpoint(run_dir: Path, generation: int, state: dict, keep: int) -> Path:
    """Write ``state`` as checkpoints/gen-<generation>.pt atomically; prune to ``keep``."""
    path = checkpoint_dir(run_dir) / f"gen-{generation:09d}.pt"
    save_torch(path, state, "the checkpoint")
    for old in list_checkpoints(run_dir)[:-keep]:
        old.unlink(missing_ok=True)
    return path


def list_checkpoints(run_dir: Path) -> list[Path]:
    """Checkpoints oldest first (stray temporary files are ignored)."""
    folder = checkpoint_dir(run_dir)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if _NAME.match(p.name))


def checkpoint_generation(path: Path) -> int:
    """The generation a checkpoint file (gen-<generation>.pt) was written at."""
    return int(_NAME.match(path.name).group(1))


def load_checkpoint(path: Path, device: torch.device) -> dict:
    """Read one checkpoint; a truncated or foreign file is a CheckpointError."""
    try:
        state = torch.load(path, map_location=device, weights_only=False)
    except (RuntimeError, EOFError, OSError, pickle.UnpicklingError, zipfile.BadZipFile,
            ValueError, KeyError, AttributeError) as exc:
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable "
                              f"({type(exc).__name__})") from None
    if not isinstance(state, dict) or "trainer" not in state:
        raise CheckpointError(f"checkpoint {path} is not an mrpm checkpoint")
    return state
