"""Training throughput: where a generation's time goes, and the update beside a plain one.

    python benchmarks/train.py [--threads 1] [--cases 2v3,3v5] [--preset NAME] [--json]
                               [--generations 3] [--parts updates,rollout,generation,ppo]
                               [--rollout-batch 1024]
                               [--set section.key=value ...]

Per case (the case's own preset unless --preset), it prints:

1. update samples/s of x_PG's MADDPG step at batch 256, 4096 and 16384, on rows whose
   network inputs are stored (the trainer's path), beside the same step when every sampled
   row's inputs are recomputed from the raw observation first (the path before inputs were
   stored), and beside a straightforward ``nn.Linear`` MADDPG update of the same sizes
   (actor and critic MLPs on already-made inputs, run on its own);
2. rollout env steps/s: the bare scene with random actions, the scene with the network
   inputs computed every step, and with x_PG acting on them (B = 1024 episodes);
3. a few generations of MRPM training timed phase by phase: rollout (scene + inputs +
   actors), storing rows, updates, DE and elite selection, tests; and the loop's update
   samples/s;
4. a few iterations of MAPPO and IPPO training, phase by phase: rollout (scene, inputs,
   Gaussian samples), batch (values, GAE, old log-probabilities), updates, tests; env
   steps/s over the iteration and within the rollout, and update samples/s (one sample is
   one defender at one step; ``--parts`` picks which of the four to run).

Run it on a quiet machine; the thread count and the load are in the header.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from contextlib import contextmanager

import torch
from torch import nn

from mrpm_cli import rng
from mrpm_cli.config import build_config
from mrpm_cli.learners import trainer as trainer_module
from mrpm_cli.learners.buffer import Batch
from mrpm_cli.learners.maddpg import MADDPG
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.scene import MRPE


def _best(fn, repeats: int = 5) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _filled_learner(cfg, rows: int) -> tuple[MADDPG, torch.Tensor, torch.Tensor]:
    """x_PG's learner with ``rows`` buffer rows from real random-action play, and the raw
    observations of those rows (for the recompute path)."""
    gen = torch.Generator().manual_seed(0)
    pg = MADDPG(cfg.scene, cfg.net, cfg.maddpg, torch.device("cpu"), gen)
    env = MRPE(cfg.scene)
    B = max(1, rows // 100)
    state, obs = env.reset(rng.train_seeds(0, 0, B))
    raw, nxt = [], []
    while sum(o.shape[0] for o in raw) < rows:
        a = torch.rand(B, cfg.scene.n_def, 5, generator=gen)
        state, obs2, _ = env.step(state, a)
        raw.append(obs)
        nxt.append(obs2)
        x, fr = pg.features.inputs(obs)
        x2, fr2 = pg.features.inputs(obs2)
        pg.buffer.add(Batch(x, a, torch.randn(B, cfg.scene.n_def), x2,
                            torch.zeros(B, cfg.scene.n_def), torch.ones(B, cfg.scene.n_def),
                            frame=fr, next_frame=fr2))
        obs = obs2
    return pg, torch.cat(raw)[:rows], torch.cat(nxt)[:rows]


def time_updates(cfg, batches: list[int]) -> list[dict]:
    pg, raw, nxt = _filled_learner(cfg, 20000)
    gen = torch.Generator().manual_seed(1)
    out = []
    for bs in batches:
        pg.cfg = dataclasses.replace(pg.cfg, batch_size=bs)
        stored = _best(lambda: pg.updates(1, gen), 3)

        def recompute():  # the old path: every sampled row's inputs from its observation
            idx = torch.randint(0, raw.shape[0], (bs,), generator=gen)
            b = pg.buffer.sample(bs, gen)
            x, fr = pg.features.inputs(raw[idx])
            x2, fr2 = pg.features.inputs(nxt[idx])
            pg._step(dataclasses.replace(b, inputs=x, next_inputs=x2, frame=fr, next_frame=fr2), gen)

        again = _best(recompute, 3)
        plain = _best(_plain_update(cfg, pg.features.out_dim, bs), 3)
        out.append({"batch": bs, "stored_samples_s": bs / stored,
                    "recompute_samples_s": bs / again, "plain_linear_samples_s": bs / plain})
    return out


def _plain_update(cfg, in_dim: int, bs: int):
    """A straightforward MADDPG step with nn.Linear MLPs of the preset's widths on
    already-made inputs: per defender one actor and one critic, the critic on all inputs and
    actions; a critic step and an actor step."""
    n, L = cfg.scene.n_def, cfg.net.layers
    torch.manual_seed(0)

    def mlp(i, w, o):
        dims = [i] + [w] * (L - 1) + [o]
        layers = []
        for a, b in zip(dims[:-1], dims[1:]):
            layers += [nn.Linear(a, b), nn.ReLU()]
        return nn.Sequential(*layers[:-1])

    actors = [mlp(in_dim, cfg.net.actor_width, 5) for _ in range(n)]
    critics = [mlp(n * (in_dim + 5), cfg.net.critic_width, 1) for _ in range(n)]
    targets = [mlp(n * (in_dim + 5), cfg.net.critic_width, 1) for _ in range(n)]
    a_opt = torch.optim.Adam([p for m in actors for p in m.parameters()])
    c_opt = torch.optim.Adam([p for m in critics for p in m.parameters()])
    x, x2 = torch.randn(bs, n, in_dim), torch.randn(bs, n, in_dim)
    act, r = torch.rand(bs, n, 5), torch.randn(bs, n)

    def step():
        with torch.no_grad():
            a2 = torch.cat([torch.sigmoid(m(x2[:, i])) for i, m in enumerate(actors)], -1)
            joint2 = torch.cat([x2.reshape(bs, -1), a2], -1)
            y = r + 0.95 * torch.cat([t(joint2) for t in targets], -1)
        joint = torch.cat([x.reshape(bs, -1), act.reshape(bs, -1)], -1)
        loss = ((torch.cat([c(joint) for c in critics], -1) - y) ** 2).mean()
        c_opt.zero_grad()
        loss.backward()
        c_opt.step()
        fresh = [torch.sigmoid(m(x[:, i])) for i, m in enumerate(actors)]
        q = 0
        for i, c in enumerate(critics):
            a = [fresh[j] if j == i else act[:, j] for j in range(n)]
            q = q + c(torch.cat([x.reshape(bs, -1)] + a, -1)).mean()
        a_opt.zero_grad()
        (-q).backward()
        a_opt.step()

    return step


def time_rollout(cfg, B: int = 1024, steps: int = 50) -> dict:
    env = MRPE(cfg.scene)
    gen = torch.Generator().manual_seed(0)
    pg = MADDPG(cfg.scene, cfg.net, cfg.maddpg, torch.device("cpu"), gen)
    a = torch.rand(B, cfg.scene.n_def, 5, generator=gen)

    def run(mode):
        state, obs = env.reset(rng.train_seeds(0, 0, B))
        for _ in range(steps):
            act = a
            if mode != "bare":
                x, fr = pg.features.inputs(obs)
                if mode == "policy":
                    act = pg.explore(x, fr, gen)
            state, obs, _ = env.step(state, act)

    with torch.inference_mode():  # as play() runs them
        t = {m: _best(lambda: run(m), 2) for m in ("bare", "inputs", "policy")}
    rate = {m: B * steps / v for m, v in t.items()}
    return {"episodes": B, "bare_steps_s": rate["bare"], "inputs_steps_s": rate["inputs"],
            "policy_steps_s": rate["policy"], "policy_over_bare": rate["policy"] / rate["bare"]}


@contextmanager
def _timed(totals: dict, key: str, obj, name: str):
    """Wrap ``obj.name`` so that its calls add their time to ``totals[key]``."""
    original = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - t0

    setattr(obj, name, wrapper)
    try:
        yield
    finally:
        setattr(obj, name, original)


def time_generations(cfg, generations: int) -> dict:
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, method="mrpm"))
    trainer = Trainer(cfg, torch.device("cpu"))
    trainer.step()  # warm-up, and a first buffer fill
    totals: dict[str, float] = {}
    upd0 = trainer.grad_updates
    learner = trainer.learner
    with _timed(totals, "rollout", trainer_module, "play"), \
            _timed(totals, "store rows", learner.pg, "remember"), \
            _timed(totals, "updates", learner.pg, "update"), \
            _timed(totals, "DE + elite", learner.population, "select"), \
            _timed(totals, "DE + elite", learner, "_insert"), \
            _timed(totals, "DE + elite", learner.population, "next_trials"), \
            _timed(totals, "tests", trainer, "test"):
        t0 = time.perf_counter()
        for _ in range(generations):
            trainer.step()
        total = time.perf_counter() - t0
    totals["rollout"] -= totals.get("tests", 0.0)  # tests play through play() too
    samples = (trainer.grad_updates - upd0) * cfg.maddpg.batch_size
    return {"seconds_per_generation": total / generations,
            "split": {k: v / generations for k, v in totals.items()},
            "loop_samples_s": samples / total,
            "updates_samples_s": samples / max(totals.get("updates", 0.0), 1e-9)}


def time_ppo(cfg, method: str, iterations: int) -> dict:
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, method=method))
    trainer = Trainer(cfg, torch.device("cpu"))
    trainer.step()  # warm-up
    totals: dict[str, float] = {}
    steps0, upd0 = trainer.env_steps, trainer.grad_updates
    with _timed(totals, "rollout", trainer_module, "play"), \
            _timed(totals, "batch", trainer.learner, "_batch"), \
            _timed(totals, "updates", trainer.learner.ppo, "update"), \
            _timed(totals, "tests", trainer, "test"):
        t0 = time.perf_counter()
        for _ in range(iterations):
            trainer.step()
        total = time.perf_counter() - t0
    totals["rollout"] -= totals.get("tests", 0.0)
    env_steps = trainer.env_steps - steps0
    samples = (trainer.grad_updates - upd0) * cfg.ppo.minibatch * cfg.scene.n_def
    return {"seconds_per_iteration": total / iterations,
            "split": {k: v / iterations for k, v in totals.items()},
            "env_steps_s": env_steps / total,
            "rollout_env_steps_s": env_steps / max(totals["rollout"], 1e-9),
            "update_samples_s": samples / max(totals.get("updates", 0.0), 1e-9),
            "episodes": cfg.ppo.episodes, "minibatch": cfg.ppo.minibatch}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cases", default="2v3,3v5")
    ap.add_argument("--preset", default=None, help="preset (default: each case's own)")
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--batches", default="256,4096,16384")
    ap.add_argument("--rollout-batch", type=int, default=1024,
                    help="episodes of the rollout part (issue 43 compares at 4096)")
    ap.add_argument("--parts", default="updates,rollout,generation,ppo")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    head = {"torch": torch.__version__, "threads": torch.get_num_threads(),
            "cpus": os.cpu_count(), "load": round(os.getloadavg()[0], 2)}
    report = {"header": head, "cases": {}}
    for case in args.cases.split(","):
        cfg = build_config(args.preset or case, case, args.overrides)
        parts, r = args.parts.split(","), {}
        if "updates" in parts:
            r["updates"] = time_updates(cfg, [int(b) for b in args.batches.split(",")])
        if "rollout" in parts:
            r["rollout"] = time_rollout(cfg, args.rollout_batch)
        if "generation" in parts:
            r["generation"] = time_generations(cfg, args.generations)
        if "ppo" in parts:
            r["ppo"] = {m: time_ppo(cfg, m, args.generations) for m in ("mappo", "ippo")}
        report["cases"][case] = r
    report["header"]["load_after"] = round(os.getloadavg()[0], 2)
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print("training benchmark  " + "  ".join(f"{k} {v}" for k, v in head.items()))
    for case, r in report["cases"].items():
        if "updates" in r:
            print(f"\n{case}: update samples/s")
            print(f"{'batch':>7s} {'stored inputs':>14s} {'recomputed':>11s} {'plain nn.Linear':>16s}")
            for u in r["updates"]:
                print(f"{u['batch']:7d} {u['stored_samples_s']:14,.0f} "
                      f"{u['recompute_samples_s']:11,.0f} {u['plain_linear_samples_s']:16,.0f}")
        if "rollout" in r:
            ro = r["rollout"]
            print(f"{case}: rollout env steps/s (B = {ro['episodes']}): bare "
                  f"{ro['bare_steps_s']:,.0f}, with inputs {ro['inputs_steps_s']:,.0f}, with "
                  f"inputs and x_PG {ro['policy_steps_s']:,.0f} ({ro['policy_over_bare']:.2f} of bare)")
        if "generation" in r:
            g = r["generation"]
            split = ", ".join(f"{k} {v:.2f}" for k, v in g["split"].items())
            print(f"{case}: one generation {g['seconds_per_generation']:.2f} s ({split}); loop "
                  f"{g['loop_samples_s']:,.0f} update samples/s, {g['updates_samples_s']:,.0f} "
                  f"within the updates")
        for m, p in r.get("ppo", {}).items():
            split = ", ".join(f"{k} {v:.2f}" for k, v in p["split"].items())
            print(f"{case}: {m} iteration ({p['episodes']} episodes, minibatch {p['minibatch']}) "
                  f"{p['seconds_per_iteration']:.2f} s ({split}); {p['env_steps_s']:,.0f} env "
                  f"steps/s ({p['rollout_env_steps_s']:,.0f} in the rollout), "
                  f"{p['update_samples_s']:,.0f} update samples/s")
    print(f"\nload after {report['header']['load_after']}")


if __name__ == "__main__":
    main()
