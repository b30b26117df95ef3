"""Episodes per second of the scripted defenders, through the path `mrpm evaluate` takes.

    python benchmarks/scripted.py --threads 1 --cases 2v3,3v5 --names assign --episodes 2048

For every case and defender it plays ``--episodes`` held-out episodes (evaluation seeds
from 0, batches of the preset's ``eval.batch_size``, finished episodes dropped as they end,
as `mrpm evaluate` does) after a warm-up batch of 64, and prints the wall and CPU seconds,
episodes per wall second and the success rate. The header prints the load average before
and after: a busy machine lowers episodes/s, and the CPU seconds less so.
No numbers here are asserted by tests.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mrpm_cli.config import build_config  # noqa: E402
from mrpm_cli.evaluation import evaluate_policy  # noqa: E402
from mrpm_cli.evaluation import scripted_policy  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="2v3,3v5")
    ap.add_argument("--names", default="greedy,assign")
    ap.add_argument("--episodes", type=int, default=2048)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    dev = torch.device("cpu")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'case':>5} {'defender':>8} {'episodes':>9} {'wall s':>7} {'cpu s':>7} "
          f"{'episodes/s':>11} {'SR':>7}")
    for case in args.cases.split(","):
        cfg = build_config(case, case=case)
        for name in args.names.split(","):
            def make(env, name=name):
                return scripted_policy(name, cfg)
            evaluate_policy(cfg, make, 64, 0, dev, quiet=True)  # warm-up
            t0, c0 = time.perf_counter(), time.process_time()
            summary, _ = evaluate_policy(cfg, make, args.episodes, 0, dev, quiet=True)
            s, c = time.perf_counter() - t0, time.process_time() - c0
            print(f"{case:>5} {name:>8} {args.episodes:>9} {s:>7.1f} {c:>7.1f} "
                  f"{args.episodes / s:>11.1f} {summary.success_rate:>7.2%}", flush=True)
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
