"""Training throughput: generations per minute, environment steps and gradient updates per
second, and what batching the population buys.

    python benchmarks/train.py [--threads 1] [--generations 5] [--cases 2v3,3v5] [--preset NAME]

For each case and method it runs a few generations of the preset (after one warm-up
generation) and prints generations/min, training env steps/s and MADDPG updates/s. The
second table plays one generation's population rollout (P teams x K episodes, noise-free)
as one batched pass and as P sequential single-team passes, same episodes. Run it on a
quiet machine; the thread count is in the header.
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from mrpm_cli import rng
from mrpm_cli.config import build_config
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.policies.networks import TeamActors, population_policy, team_policy
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play


def time_methods(case: str, preset: str, generations: int) -> list[tuple]:
    rows = []
    for method in ("mrpm", "mrpm-we", "maddpg", "de"):
        cfg = build_config(preset, case, [f"train.method={method}", "maddpg.warmup=0",
                                          f"train.test_every={10**9}"])
        trainer = Trainer(cfg, torch.device("cpu"))
        trainer.step()  # warm-up (and a first buffer fill)
        steps0, upd0, t0 = trainer.env_steps, trainer.grad_updates, time.perf_counter()
        for _ in range(generations):
            trainer.step()
        dt = time.perf_counter() - t0
        rows.append((case, method, generations / dt * 60, (trainer.env_steps - steps0) / dt,
                     (trainer.grad_updates - upd0) / dt))
    return rows


def time_batching(case: str, preset: str) -> tuple:
    cfg = build_config(preset, case)
    P, K = cfg.de.population, cfg.train.episodes_per_team
    env = MRPE(cfg.scene)
    actors = TeamActors.from_config(P, cfg.scene, cfg.net, generator=torch.Generator().manual_seed(0))
    seeds = rng.train_seeds(0, 0, P * K)
    play(env, population_policy(actors), seeds, cfg.reward)  # warm-up
    t0 = time.perf_counter()
    play(env, population_policy(actors), seeds, cfg.reward)
    batched = time.perf_counter() - t0
    t0 = time.perf_counter()
    for p in range(P):
        play(env, team_policy(actors, p), seeds[p * K:(p + 1) * K], cfg.reward)
    sequential = time.perf_counter() - t0
    return case, P, K, batched, sequential


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--generations", type=int, default=5)
    ap.add_argument("--cases", default="2v3,3v5")
    ap.add_argument("--preset", default=None, help="preset (default: each case's own)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cases = args.cases.split(",")
    print(f"training benchmark  torch {torch.__version__}  threads {torch.get_num_threads()}  "
          f"cpus {os.cpu_count()}  load {os.getloadavg()[0]:.2f}")
    print(f"{'case':5s} {'method':8s} {'gen/min':>9s} {'env steps/s':>12s} {'updates/s':>10s}")
    for case in cases:
        for row in time_methods(case, args.preset or case, args.generations):
            print(f"{row[0]:5s} {row[1]:8s} {row[2]:9.1f} {row[3]:12,.0f} {row[4]:10.1f}")
    print()
    print(f"{'case':5s} {'P':>3s} {'K':>3s} {'batched s':>10s} {'sequential s':>13s} {'speed-up':>9s}")
    for case in cases:
        c, p, k, b, s = time_batching(case, args.preset or case)
        print(f"{c:5s} {p:3d} {k:3d} {b:10.3f} {s:13.3f} {s / b:8.1f}x")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
