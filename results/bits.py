"""Committed per-episode success bits (``successes.npy``, ``np.packbits``) and the paired
test made from them; shared by ``table4.py`` and ``scenes.py``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrpm_cli.evaluation import paired_test
from mrpm_cli.runs.h5 import read_table

BITS = "successes.npy"


def success_bits(folder: Path, episodes: int) -> np.ndarray | None:
    """A folder's episodes' successes: its successes.npy, made from its eval.h5 where only
    that is here; None if it has neither."""
    bits = folder / BITS
    if not bits.is_file() and (folder / "eval.h5").is_file():
        np.save(bits, np.packbits(read_table(folder / "eval.h5")[0]["success"].astype(bool)))
    if not bits.is_file():
        return None
    return np.unpackbits(np.load(bits))[:episodes].astype(bool)


def versus(folder: Path, other: Path, episodes: int, root: Path) -> dict | None:
    """The paired test of ``folder`` against ``other`` on the same episodes, with the other
    folder relative to ``root`` as ``against``; None without both folders' bits."""
    a, b = success_bits(folder, episodes), success_bits(other, episodes)
    if a is None or b is None:
        return None
    return {**paired_test(a, b).to_dict(), "against": str(other.relative_to(root))}
