"""Bit-identity of training across two code trees: every method learns the same weights and
metrics (issue 39's check of the learner refactor; reusable for any refactor).

    git archive REV | tar -x -C /tmp/before --one-top-level=tree   # the code before
    python benchmarks/identity.py record /tmp/before/tree /tmp/ref  # train every case there
    python benchmarks/identity.py record . /tmp/new                 # and here
    NEW_TREE=. python benchmarks/identity.py compare /tmp/ref /tmp/new

Every case trains on the 2v3 preset with --threads 1 for 4 generations, with tests at 2 and
4, elite insertions at 2 and 4 (sync_every 2), checkpoints at 2 and 4; MADDPG alone passes
its warm-up after generation 0. Compared: best_team.pt, both checkpoints (every tensor and
number, by path, RNG states included) and every value of metrics.h5 but wall_time, old
columns under today's names (``mrpm_cli/runs/metrics.py``); a dropped old column must be
NaN throughout or a copy of a kept one. Exit status: the number of cases that differ.
About 2 minutes per tree on a quiet core.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import torch

COMMON = ["train.test_every=2", "train.test_episodes=8", "train.checkpoint_every=2",
          "train.sync_every=2", "train.episodes_per_team=2", "train.max_minutes=0",
          "de.population=4", "maddpg.episodes_per_generation=4",
          "maddpg.updates_per_generation=3", "maddpg.batch_size=64", "maddpg.warmup=3000",
          "ppo.episodes=16", "ppo.minibatch=512", "ppo.epochs=2"]
CASES = {
    "mrpm": ["train.method=mrpm"],
    "mrpm-we": ["train.method=mrpm-we"],
    "maddpg": ["train.method=maddpg"],
    "de": ["train.method=de"],
    "mappo": ["train.method=mappo"],
    "ippo": ["train.method=ippo"],
    # the other paths through the inputs and frames
    "mrpm-entity": ["train.method=mrpm", "net.encoder=entity"],
    "mrpm-velocity": ["train.method=mrpm", "net.velocity_commands=true"],
    "maddpg-noego": ["train.method=maddpg", "net.ego_frame=false", "maddpg.n_step=1",
                     "maddpg.twin_critics=true", "maddpg.critic_atoms=11"],
    "ippo-entity": ["train.method=ippo", "net.encoder=entity"],
}
SKIP = {"wall_time", "minutes"}  # time, not learning


def record(tree: Path, out: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(tree))
    for name, sets in CASES.items():
        args = [sys.executable, "-m", "mrpm_cli", "train", "--preset", "2v3", "-g", "4",
                "--threads", "1", "--quiet", "--out", str(out / name)]
        for s in COMMON + sets:
            args += ["--set", s]
        subprocess.run(args, check=True, env=env, cwd=tree, stdout=subprocess.DEVNULL)
        print("recorded", name, flush=True)


def leaves(obj, path=""):
    """(path, value) of every tensor and number in a nested state."""
    if isinstance(obj, dict):
        for k in sorted(obj, key=str):
            yield from leaves(obj[k], f"{path}/{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from leaves(v, f"{path}/{i}")
    elif isinstance(obj, torch.Tensor) or isinstance(obj, (int, float, bool)) or obj is None:
        yield path, obj


def same(a, b) -> bool:
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.dtype == b.dtype and a.shape == b.shape and torch.equal(
            torch.nan_to_num(a, nan=0.5) if a.is_floating_point() else a,
            torch.nan_to_num(b, nan=0.5) if b.is_floating_point() else b) and bool(
            (a.isnan() == b.isnan()).all() if a.is_floating_point() else True)
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (np.isnan(a) and np.isnan(b))
    return type(a) is type(b) and a == b


def compare_state(a: dict, b: dict, label: str) -> tuple[list[str], int]:
    la = {k: v for k, v in leaves(a) if k.split("/")[-1] not in SKIP}
    lb = {k: v for k, v in leaves(b) if k.split("/")[-1] not in SKIP}
    # a None entry (nothing stored) may be left out: MADDPG's and PPO's last_fitness
    bad = [f"{label}: only in old: {p}" for p in sorted(set(la) - set(lb)) if la[p] is not None]
    bad += [f"{label}: only in new: {p}" for p in sorted(set(lb) - set(la)) if lb[p] is not None]
    dropped = sorted(p for p in set(la) - set(lb) if la[p] is None)
    bad += [f"(note) {label}: None entries left out: {dropped}"] if dropped else []
    bad += [f"{label}: {p} differs" for p in sorted(set(la) & set(lb)) if not same(la[p], lb[p])]
    return bad, len(set(la) & set(lb))


def compare(ref: Path, new: Path) -> int:
    sys.path.insert(0, os.environ.get("NEW_TREE", "."))
    try:
        from mrpm_cli.runs.metrics import renamed_columns  # old column names -> new
    except ImportError:  # before the rename
        renamed_columns = None
    failures = 0
    for name in CASES:
        a, b = ref / name, new / name
        problems, counts = [], {}
        for pt in ["best_team.pt"] + sorted(p.relative_to(a).as_posix()
                                            for p in (a / "checkpoints").glob("*.pt")):
            sa = torch.load(a / pt, weights_only=False)
            sb = torch.load(b / pt, weights_only=False)
            bad, n = compare_state(sa, sb, pt)
            problems += bad
            counts[pt] = n
        with h5py.File(a / "metrics.h5") as fa, h5py.File(b / "metrics.h5") as fb:
            old_cols = {k: fa[k][()] for k in fa}
            new_cols = {k: fb[k][()] for k in fb}
            method = fa.attrs["method"]
        OLD_NAMES = ({} if renamed_columns is None else
                     renamed_columns(list(old_cols), method))
        values, notes = 0, []
        for old, col in old_cols.items():
            if old in SKIP:
                continue
            target = OLD_NAMES.get(old, old)
            if target is None:  # dropped: must be NaN throughout or a copy of a kept column
                x = np.asarray(col, dtype=float)
                copy_of = [k for k, v in old_cols.items() if k != old and np.shape(v) == x.shape
                           and OLD_NAMES.get(k, k) is not None and np.array_equal(v, x, equal_nan=True)]
                if not (np.isnan(x).all() or copy_of):
                    problems.append(f"metrics: dropped {old} is neither NaN nor a copy")
                else:
                    notes.append(f"dropped {old}: " + ("NaN throughout" if np.isnan(x).all()
                                                        else f"a copy of {copy_of[0]}"))
                continue
            if target not in new_cols:
                problems.append(f"metrics: {old} -> {target} missing")
                continue
            x, y = np.asarray(col), np.asarray(new_cols[target])
            if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
                problems.append(f"metrics: {old} -> {target} differs: {x} vs {y}")
            values += x.size
        dropped = sorted(k for k in old_cols if OLD_NAMES.get(k, k) is None)
        notes += [p[7:] for p in problems if p.startswith("(note)")]
        problems = [p for p in problems if not p.startswith("(note)")]
        status = "IDENTICAL" if not problems else "DIFFERENT"
        print(f"{name:14s} {status}: "
              + ", ".join(f"{k} {v} leaves" for k, v in counts.items())
              + f"; {values} metric values in {len(old_cols) - len(dropped) - len(SKIP & set(old_cols))}"
              f" columns; dropped {dropped}; new-only columns "
              f"{sorted(set(new_cols) - {OLD_NAMES.get(k, k) for k in old_cols})}")
        for p in problems:
            print("   ", p)
        for note in notes:
            print("    note:", note)
        failures += bool(problems)
    return failures


if __name__ == "__main__":
    mode, x, y = sys.argv[1], Path(sys.argv[2]).resolve(), Path(sys.argv[3]).resolve()
    if mode == "record":
        record(x, y)
    else:
        sys.exit(compare(x, y))
