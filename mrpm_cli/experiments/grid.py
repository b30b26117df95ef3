"""``--grid SECTION.KEY=V1,V2`` (repeatable) on a sweep: the product of the listed settings.

Each grid point is a tuple of ``section.key=value`` overrides, applied to a job after the
sweep's ``--set`` overrides. It names the job's run folder by a suffix (``-lr_actor=3e-4``,
``-lr_actor=3e-4-layers=2``: the key without its section, unless two grid keys share a
name) and labels its table row and curve (``lr_actor=3e-4 layers=2``). A sweep without
``--grid`` has the one empty point, and its folders keep the names they always had.
"""

from __future__ import annotations

import itertools

from ..config import ConfigError, apply_override, load_config
from ..errors import echo

# What a sweep sets itself, per job: a grid over them would collide with --methods,
# --rewards, --seeds and --case.
SWEPT = {"train.method": "--methods", "reward.variant": "--rewards", "train.seed": "--seeds",
         "scene.n_def": "--case", "scene.n_int": "--case"}
_UNSAFE = set('/\\\0 \t\n:*?"<>|')  # characters a folder name must not hold


def parse_grid(specs: list[str] | None, preset: str | None = None) -> list[tuple[str, ...]]:
    """``--grid`` options -> the grid points (one tuple of overrides each, in the order
    given, the last key varying fastest); ``[()]`` without any. Every key and value is
    checked against the preset's config (ConfigError, one line)."""
    axes: list[list[str]] = []
    keys: list[str] = []
    base = load_config(preset, None, None) if specs else None
    for spec in specs or []:
        key, eq, values = spec.partition("=")
        key = key.strip()
        items = [v.strip() for v in values.split(",") if v.strip()]
        if not eq or not key or not items:
            raise ConfigError(f"--grid {echo(repr(spec))} must look like SECTION.KEY=V1,V2")
        if key in SWEPT:
            raise ConfigError(f"--grid {echo(key)}: the sweep sets it itself (use {SWEPT[key]})")
        if key in keys:
            raise ConfigError(f"--grid {echo(key)} is given twice: list all its values in one "
                              f"--grid")
        if len(set(items)) < len(items):
            raise ConfigError(f"--grid {echo(key)} lists a value twice")
        for value in items:
            if _UNSAFE & set(value):
                raise ConfigError(f"--grid {echo(key)}={echo(value)}: a grid value names run "
                                  f"folders and may not hold / \\ : * ? \" < > | or spaces")
            apply_override(base, f"{key}={value}").validate()  # unknown key, bad value: one line
        keys.append(key)
        axes.append([f"{key}={v}" for v in items])
    return [tuple(point) for point in itertools.product(*axes)]


def _short(point: tuple[str, ...]) -> list[str]:
    names = [a.split("=", 1)[0].split(".", 1)[1] for a in point]
    return [a.split(".", 1)[1] if names.count(n) == 1 else a for a, n in zip(point, names)]


def grid_label(point: tuple[str, ...]) -> str:
    """``("maddpg.lr_actor=3e-4", "net.layers=2")`` -> ``"lr_actor=3e-4 layers=2"``; ""
    for the empty point."""
    return " ".join(_short(point))


def grid_suffix(point: tuple[str, ...]) -> str:
    """The run folder's suffix: ``-lr_actor=3e-4-layers=2``; "" for the empty point."""
    return "".join(f"-{s}" for s in _short(point))
