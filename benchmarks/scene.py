"""Throughput of the batched MRPE scene (and of VMAS's ``simple_tag`` for comparison).

    python benchmarks/scene.py                      # torch's default thread count
    python benchmarks/scene.py --threads 1 --steps 200 --batches 1,256,4096,16384 --cases 2v3,3v5

Run it on a quiet machine (nothing else heavy running; the header prints the load average
before and after): the numbers are wall-clock throughput and a busy CPU lowers them.

For every case and batch size B it reports, after a warm-up:

- ``env``: ``MRPE.step`` alone (dynamics, collisions, events and the observations), with
  random defender actions drawn before timing (the RNG is not timed);
- ``train``: what a rollout does per step (``scene/rollout.py``): ``MRPE.step`` +
  ``usual_reward`` + ``step_sharp_values``;
- env steps/s = B x steps / s; agent steps/s = env steps/s x (n_def + n_int);
- memory: bytes per episode of the scene state plus one observation (every tensor is
  (B, ...), so the total is linear in B), and the process's peak RSS at the end;
- if ``vmas`` is importable: VMAS ``simple_tag`` with the same number of agents
  (n_def adversaries, n_int good agents, the scenario's default 2 landmarks and 10 physics
  substeps), the same B, random continuous actions, and the ratio mrpm / VMAS (env steps/s;
  VMAS's step also computes rewards and observations, so ``train`` is the closer match).

Episodes that reach T are reset outside the timed region. No numbers here are asserted by
tests.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mrpm_cli import rng  # noqa: E402
from mrpm_cli.config import build_config  # noqa: E402
from mrpm_cli.rewards import step_sharp_values, usual_reward  # noqa: E402
from mrpm_cli.scene.mrpe import MRPE  # noqa: E402

POOL = 16  # pre-drawn action batches, cycled


def _timed(step_fn, reset_fn, steps: int, warmup: int, max_seconds: float) -> tuple[float, int]:
    """Seconds per step (mean over the timed steps) and the number of steps timed."""
    for k in range(warmup):
        step_fn(k)
    total, done = 0.0, 0
    while done < steps and (done < 5 or total < max_seconds):
        reset_fn()
        t0 = time.perf_counter()
        step_fn(done)
        total += time.perf_counter() - t0
        done += 1
    return total / done, done


def bench_mrpe(case: str, b: int, steps: int, warmup: int, max_seconds: float) -> dict:
    cfg = build_config(case=case)
    scene, reward = cfg.scene, cfg.reward
    env = MRPE(scene)
    gen = torch.Generator().manual_seed(0)
    actions = torch.rand(POOL, b, scene.n_def, 5, generator=gen)
    seeds = rng.train_seeds(0, 0, b)
    box: dict = {}

    def reset(force: bool = False):
        if force or box["state"].step >= scene.n_steps:
            box["state"], box["obs"] = env.reset(seeds)

    def env_step(k: int):
        box["state"], box["obs"], box["ev"] = env.step(box["state"], actions[k % POOL])

    def train_step(k: int):
        state, obs, ev = env.step(box["state"], actions[k % POOL])
        usual_reward(state.pos, state.running, state.arrived, scene, reward, env.center)
        step_sharp_values(ev.nearest, ev.intercepted_by, ev.arrived, ev.def_damaged,
                          state.step, scene, reward, env.dtype)
        box["state"] = state

    with torch.no_grad():
        reset(force=True)
        env_s, n_env = _timed(env_step, reset, steps, warmup, max_seconds)
        reset(force=True)
        train_s, _ = _timed(train_step, reset, steps, warmup, max_seconds)
    return {"env_s": env_s, "train_s": train_s, "steps": n_env,
            "bytes": _state_bytes(box["state"], box["obs"])}


def _state_bytes(state, obs) -> int:
    """Bytes held by the state's tensors and one observation (shared storage counted once)."""
    seen, total = set(), 0
    for t in [getattr(state, f) for f in state.__dataclass_fields__] + [obs]:
        if isinstance(t, torch.Tensor):
            s = t.untyped_storage()
            if s.data_ptr() not in seen:
                seen.add(s.data_ptr())
                total += s.nbytes()
    return total


def bench_vmas(vmas, n_def: int, n_int: int, b: int, steps: int, warmup: int,
               max_seconds: float) -> float:
    env = vmas.make_env("simple_tag", num_envs=b, device="cpu", continuous_actions=True,
                        num_good_agents=n_int, num_adversaries=n_def, seed=0)
    gen = torch.Generator().manual_seed(0)
    n = len(env.agents)
    pool = [[(torch.rand(b, 2, generator=gen) * 2 - 1) * a.u_range for a in env.agents]
            for _ in range(POOL)]
    assert n == n_def + n_int
    env.reset()
    with torch.no_grad():
        sec, _ = _timed(lambda k: env.step(pool[k % POOL]), lambda: None, steps, warmup,
                        max_seconds)
    return sec


def _fmt(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:.2f}M"
    if x >= 1e3:
        return f"{x / 1e3:.1f}k"
    return f"{x:.0f}"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--steps", type=int, default=200, help="timed steps per measurement (max)")
    ap.add_argument("--warmup", type=int, default=10, help="untimed steps first")
    ap.add_argument("--max-seconds", type=float, default=3.0,
                    help="stop a measurement after this much timed wall clock (>= 5 steps)")
    ap.add_argument("--batches", default="1,256,4096,16384")
    ap.add_argument("--cases", default="2v3,3v5")
    ap.add_argument("--no-vmas", action="store_true", help="skip the VMAS comparison")
    args = ap.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    batches = [int(x) for x in args.batches.split(",")]
    cases = args.cases.split(",")

    vmas, vmas_note = None, "VMAS: skipped (--no-vmas)"
    if not args.no_vmas:
        try:
            import vmas  # noqa: F401
            vmas_note = f"VMAS {getattr(vmas, '__version__', '?')}: simple_tag, same agents and B"
        except ImportError:
            vmas_note = ("VMAS: not installed, comparison skipped (pip install vmas; it must "
                         "not replace the local torch)")

    load0 = os.getloadavg()
    print(f"MRPE scene benchmark  torch {torch.__version__}  threads {torch.get_num_threads()}"
          f"  (interop {torch.get_num_interop_threads()})  cpus {os.cpu_count()}"
          f"  {platform.processor() or platform.machine()}")
    print(f"load average before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}   {vmas_note}")
    print(f"timed steps: up to {args.steps} (and {args.max_seconds:g} s) per cell after "
          f"{args.warmup} warm-up; float32 on CPU; random actions")
    cols = ["case", "B", "env ms", "env st/s", "agent st/s", "train ms", "train st/s",
            "tr agent st/s", "VMAS ms", "VMAS st/s", "env/VMAS", "train/VMAS", "B/env",
            "state MiB"]
    rows = []
    for case in cases:
        nd, ni = map(int, case.lower().split("v"))
        for b in batches:
            r = bench_mrpe(case, b, args.steps, args.warmup, args.max_seconds)
            env_rate, train_rate = b / r["env_s"], b / r["train_s"]
            row = [case, str(b), f"{r['env_s'] * 1e3:.3f}", _fmt(env_rate),
                   _fmt(env_rate * (nd + ni)), f"{r['train_s'] * 1e3:.3f}", _fmt(train_rate),
                   _fmt(train_rate * (nd + ni))]
            if vmas is not None:
                v = bench_vmas(vmas, nd, ni, b, args.steps, args.warmup, args.max_seconds)
                row += [f"{v * 1e3:.3f}", _fmt(b / v), f"{v / r['env_s']:.1f}x",
                        f"{v / r['train_s']:.1f}x"]
            else:
                row += ["-"] * 4
            row += [str(r["bytes"] // b), f"{r['bytes'] / 2**20:.3g}"]
            rows.append(row)
            print("  done", case, b, file=sys.stderr, flush=True)
    widths = [max(len(c), *(len(row[i]) for row in rows)) for i, c in enumerate(cols)]
    line = "  ".join(c.rjust(w) for c, w in zip(cols, widths))
    print(line)
    print("-" * len(line))
    for row in rows:
        print("  ".join(x.rjust(w) for x, w in zip(row, widths)))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    load1 = os.getloadavg()
    print(f"st/s = environment steps per second (B x steps / s); agent st/s = st/s x "
          f"(n_def + n_int); train = env.step + usual_reward + step_sharp_values")
    print(f"B/env = bytes of state + one observation per episode (state MiB = B/env x B: "
          f"linear in B); peak RSS of the process {peak:.0f} MiB")
    print(f"load average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")


if __name__ == "__main__":
    main()
