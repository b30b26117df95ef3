"""How many held-out episodes of a run flip with the arithmetic alone.

    python benchmarks/rounding.py RUN [--episodes 100000] [--threads 1]

Plays the run's x* on the held-out episodes (evaluation seed 0) as `mrpm evaluate` does,
in float32 at the preset's evaluation batch and at half of it, and in float64 (the scene
and the actors), and prints each one's successes and the episodes whose outcome differs
from the first. A closed loop of 300 steps amplifies a rounding difference, so a few
close episodes in 10^5 flip: that is why a committed count is exact only on the platform
that made it (`arithmetic_platform`, recorded in every evaluation).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from mrpm_cli.device import arithmetic_platform
from mrpm_cli.evaluation import evaluate_policy
from mrpm_cli.runs.training import best_team_policy, load_run_config


def successes(run: Path, episodes: int, batch: int, dtype: torch.dtype) -> np.ndarray:
    dev = torch.device("cpu")
    cfg, policy = best_team_policy(run, dev, dtype=dtype)
    cfg = replace(cfg, eval=replace(cfg.eval, batch_size=batch))
    _, cols = evaluate_policy(cfg, lambda env: policy, episodes, 0, dev, quiet=True, dtype=dtype)
    return cols["success"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--episodes", type=int, default=100_000)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    batch = load_run_config(args.run).eval.batch_size
    print(f"{args.run}, {args.episodes} episodes, {args.threads} thread(s), "
          f"{arithmetic_platform(torch.device('cpu'))}")
    print(f"{'arithmetic':>10} {'batch':>6} {'successes':>9} {'seconds':>7}  flipped episodes")
    first = None
    for dtype, b in ((torch.float32, batch), (torch.float32, batch // 2), (torch.float64, batch)):
        t0 = time.perf_counter()
        s = successes(args.run, args.episodes, b, dtype)
        first = s if first is None else first
        flipped = np.nonzero(s != first)[0].tolist()
        print(f"{str(dtype).removeprefix('torch.'):>10} {b:>6} {int(s.sum()):>9} "
              f"{time.perf_counter() - t0:>7.0f}  {flipped}")


if __name__ == "__main__":
    main()
