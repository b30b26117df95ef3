"""Every hot path beside the bound the machine sets for its work.

    python benchmarks/limits.py [--threads 1] [--cases 2v3,3v5] [--batch 4096]
                                [--episodes 100000] [--json]

Per case (its committed `results/compare-55min/runs/<case>-mrpm-full-s0` run: x* and the
run's inputs), four parts, each measured and set beside a bound computed in the same run:

- ``scene``: one ``MRPE.step`` of B episodes with random actions (env steps/s);
- ``rollout``: one step as an evaluation plays it: the network inputs, x*'s actors, the
  scene step and the per-step reward terms (env steps/s);
- ``update``: one MADDPG step of x_PG at the preset's ``maddpg.batch_size`` (samples/s);
- ``evaluation``: `mrpm evaluate RUN --episodes N` as the command plays it (one batch per
  thread; seconds).

The bound of a part is the time its matrix products take at the rate this machine
achieves for exactly those shapes (FLOPs from the layer shapes: every matrix product the
part calls is recorded, then timed alone on fresh tensors) plus the time its least memory
traffic takes at the measured copy bandwidth (the scene state read and written once, the
observation written once, and for the rollout the network inputs written and read once).
The evaluation's bound is the rollout's per env step, times the env steps the episodes
took, over the threads. "of bound" = bound time / measured time (1.0: at the machine's
limit). Run it on a quiet machine; the header prints the threads and the load.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch
from torch.utils._python_dispatch import TorchDispatchMode

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from mrpm_cli import rng  # noqa: E402
from mrpm_cli.device import batch_workers  # noqa: E402
from mrpm_cli.evaluation import evaluate_policy  # noqa: E402
from mrpm_cli.rewards import step_sharp_values, usual_reward  # noqa: E402
from mrpm_cli.runs.training import best_team_actors  # noqa: E402
from mrpm_cli.scene import MRPE  # noqa: E402
from train import _best, _filled_learner  # noqa: E402  (benchmarks/train.py)

_MATMULS = {"mm", "addmm", "bmm", "baddbmm"}


class _Products(TorchDispatchMode):
    """Records the shapes (batch, m, k, n) of every matrix product called inside."""

    def __init__(self) -> None:
        super().__init__()
        self.shapes: list[tuple[int, int, int, int]] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        name = func.overloadpacket.__name__
        if name in _MATMULS:
            a, b = (args[0], args[1]) if name in ("mm", "bmm") else (args[1], args[2])
            batch = a.shape[0] if a.dim() == 3 else 1
            self.shapes.append((batch, a.shape[-2], a.shape[-1], b.shape[-1]))
        return func(*args, **(kwargs or {}))


def products(fn) -> list[tuple[int, int, int, int]]:
    with _Products() as rec:
        fn()
    return rec.shapes


def gemm_bound(shapes: list[tuple[int, int, int, int]]) -> tuple[float, float]:
    """(FLOPs, seconds) of these products at this machine's rate for each shape."""
    flops = seconds = 0.0
    cache: dict = {}
    for s in shapes:
        batch, m, k, n = s
        if s not in cache:
            a, b = torch.randn(batch, m, k), torch.randn(batch, k, n)
            cache[s] = _best(lambda: torch.bmm(a, b), 5)
        flops += 2.0 * batch * m * k * n
        seconds += cache[s]
    return flops, seconds


def bandwidth() -> float:
    """Bytes/s of a large copy (read + write counted)."""
    src, dst = torch.rand(1 << 24), torch.empty(1 << 24)  # 64 MiB each
    return 2 * src.nbytes / _best(lambda: dst.copy_(src), 5)


def tensor_bytes(*objs) -> int:
    """Bytes of every tensor in these objects (dataclasses or tensors), storage once."""
    seen, total = set(), 0
    for o in objs:
        ts = [o] if isinstance(o, torch.Tensor) else list(vars(o).values())
        for t in ts:
            if isinstance(t, torch.Tensor) and t.untyped_storage().data_ptr() not in seen:
                seen.add(t.untyped_storage().data_ptr())
                total += t.untyped_storage().nbytes()
    return total


def run_case(case: str, batch: int, episodes: int, bw: float) -> dict:
    run = ROOT / "results/compare-55min/runs" / f"{case}-mrpm-full-s0"
    dev = torch.device("cpu")
    cfg, actors = best_team_actors(run, dev)
    env = MRPE(cfg.scene, dev)
    gen = torch.Generator().manual_seed(0)
    state, obs = env.reset(rng.eval_seeds(0, 0, batch, dev))
    out: dict = {"run": str(run.relative_to(ROOT)), "batch": batch}
    with torch.inference_mode():
        for _ in range(30):  # into the episodes
            state, obs, _ = env.step(state, actors.forward_team(obs, 0))
        actions = torch.rand(batch, cfg.scene.n_def, 5, generator=gen)

        def scene():
            return env.step(state, actions)

        def rollout():
            a = actors.forward_team(obs, 0)
            s, _, ev = env.step(state, a)
            usual_reward(s.pos, s.running, s.arrived, cfg.scene, cfg.reward, env.center)
            step_sharp_values(ev.nearest, ev.intercepted_by, ev.arrived, ev.def_damaged,
                              s.step, cfg.scene, cfg.reward, env.dtype)

        new, new_obs, _ = scene()
        scene_bytes = 2 * tensor_bytes(state) + tensor_bytes(new_obs)
        x, _ = actors.inputs(obs)
        roll_bytes = scene_bytes + 2 * tensor_bytes(x)
        for name, fn, nbytes in (("scene", scene, scene_bytes), ("rollout", rollout, roll_bytes)):
            flops, gemm_s = gemm_bound(products(fn))
            measured = _best(fn, 10)
            bound = gemm_s + nbytes / bw
            out[name] = {"env_steps_s": batch / measured, "bound_env_steps_s": batch / bound,
                         "of_bound": bound / measured, "gflop_per_step": flops / 1e9,
                         "gemm_s_per_step": gemm_s, "mib_per_step": nbytes / 2**20}
    pg, _, _ = _filled_learner(cfg, 20000)
    ugen = torch.Generator().manual_seed(1)
    flops, gemm_s = gemm_bound(products(lambda: pg.updates(1, ugen)))
    measured = _best(lambda: pg.updates(1, ugen), 5)
    bs = cfg.maddpg.batch_size
    out["update"] = {"batch": bs, "samples_s": bs / measured, "bound_samples_s": bs / gemm_s,
                     "of_bound": gemm_s / measured, "gflop": flops / 1e9}
    workers = batch_workers(dev)
    t0 = time.perf_counter()
    summary, cols = evaluate_policy(cfg, lambda env: actor_policy(actors), episodes, 0, dev,
                                    quiet=True, workers=workers)
    seconds = time.perf_counter() - t0
    steps = float((cols["completion_time"] / cfg.scene.dt).round().sum())
    r = out["rollout"]
    bound = steps / r["bound_env_steps_s"] / workers
    out["evaluation"] = {"episodes": episodes, "successes": summary.successes,
                         "seconds": seconds, "env_steps": steps, "bound_seconds": bound,
                         "of_bound": bound / seconds, "workers": workers}
    return out


def actor_policy(actors):
    from mrpm_cli.policies.networks import team_policy

    return team_policy(actors, 0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--cases", default="2v3,3v5")
    ap.add_argument("--batch", type=int, default=4096, help="episodes per scene/rollout step")
    ap.add_argument("--episodes", type=int, default=100_000, help="evaluation episodes")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    load0 = os.getloadavg()[0]
    bw = bandwidth()
    report = {"torch": torch.__version__, "threads": torch.get_num_threads(),
              "cpus": os.cpu_count(), "capability": torch.backends.cpu.get_cpu_capability(),
              "load_before": round(load0, 2), "copy_gb_s": bw / 1e9, "cases": {}}
    for case in args.cases.split(","):
        report["cases"][case] = run_case(case, args.batch, args.episodes, bw)
        print(f"  done {case}", file=sys.stderr, flush=True)
    report["load_after"] = round(os.getloadavg()[0], 2)
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"limits: torch {report['torch']} ({report['capability']}), threads "
          f"{report['threads']}, cpus {report['cpus']}, copy bandwidth {bw / 1e9:.1f} GB/s, "
          f"load {report['load_before']} before, {report['load_after']} after")
    print(f"{'case':4s}  {'part':10s}  {'measured':>22s}  {'bound':>22s}  {'of bound':>8s}  work")
    for case, r in report["cases"].items():
        for part in ("scene", "rollout"):
            p = r[part]
            print(f"{case:4s}  {part:10s}  {p['env_steps_s']:>11,.0f} env steps/s  "
                  f"{p['bound_env_steps_s']:>11,.0f} env steps/s  {p['of_bound']:8.2f}  "
                  f"B {r['batch']}: {p['gflop_per_step']:.3f} GFLOP and "
                  f"{p['mib_per_step']:.1f} MiB per step")
        u = r["update"]
        print(f"{case:4s}  {'update':10s}  {u['samples_s']:>13,.0f} samples/s  "
              f"{u['bound_samples_s']:>13,.0f} samples/s  {u['of_bound']:8.2f}  "
              f"batch {u['batch']}: {u['gflop']:.3f} GFLOP")
        e = r["evaluation"]
        print(f"{case:4s}  {'evaluation':10s}  {e['seconds']:>20.1f} s  "
              f"{e['bound_seconds']:>20.1f} s  {e['of_bound']:8.2f}  "
              f"{e['episodes']} episodes, {e['env_steps'] / 1e6:.1f} M env steps, "
              f"{e['workers']} batch(es) at once, {e['successes']} successes")


if __name__ == "__main__":
    main()
