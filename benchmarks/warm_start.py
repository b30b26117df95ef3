"""Does MADDPG keep a policy that already intercepts? A diagnostic of the learning signal.

    python benchmarks/warm_start.py [--case 1v2] [--freeze 20] [--generations 40]
                                    [--set section.key=value ...] [--threads 1]

x_PG (and its target) starts as an actor that imitates `greedy` (benchmarks/imitation.py,
sorted+polar inputs), so it intercepts from the first generation. MADDPG then trains as
usual (`--method maddpg` of the preset, with `--set` overrides), except that for the first
`--freeze` generations the actor's learning rate is 0, so the critic learns first. The test
of x_PG every 10 generations shows whether the critic's gradient keeps, improves or undoes
interception. If it undoes it, the reward (through the critic) pays for something else.

Two columns compare directions with pure pursuit, on 4096 buffer rows where defender 0
runs: the mean cosine between the direction to defender 0's nearest running intruder and
"actor": x_PG's acceleration command for defender 0 there;
"critic": the best of 16 full-thrust directions for defender 0 by Q_0 (the other
defenders' actions as played). 1 is pure pursuit, 0 no preference. "Q spread" is the
median over rows of max minus min Q_0 over those 16 directions.
"""

from __future__ import annotations

import argparse
import math

import torch

from imitation import demonstrations, imitate
from mrpm_cli.config import build_config
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.policies.features import ObservationFeatures
from mrpm_cli.policies.scripted import action_command
from mrpm_cli.scene import MRPE


def pursuit_cosines(trainer: Trainer, rows: int = 4096) -> tuple[float, float, float]:
    """(actor cosine, critic cosine, Q spread) as in the module doc."""
    pg, scene = trainer.pg, trainer.cfg.scene
    b = pg.buffer.sample(rows, torch.Generator().manual_seed(0))
    now = b.obs[:, 0].reshape(rows, 2, -1, 5)[:, 1, scene.n_def:]  # defender 0's intruders
    keep = (b.mask[:, 0] > 0) & (now[..., 4] > 0.5).any(1)
    # the unit vector to defender 0's nearest running intruder: its ego frame's x axis
    pursuit = ObservationFeatures(scene.n_def, scene.n_int, ego_frame=True).frame(b.obs[:, 0])
    angles = torch.arange(16) * 2 * math.pi / 16
    feats, frame = pg.features(b.obs), pg.features.frame(b.obs)
    with torch.no_grad():
        a0 = pg.actor.forward_team(feats, 0, transformed=True, frame=frame)[:, 0]
    acc = action_command(a0)[keep]
    actor_cos = (acc * pursuit[keep]).sum(1) / acc.norm(dim=-1).clamp_min(1e-12)
    q = []
    with torch.no_grad():
        for a in angles.tolist():
            act = b.actions.clone()  # (up, down, left, right, stop) for direction a
            act[:, 0] = torch.tensor([max(math.sin(a), 0), max(-math.sin(a), 0),
                                      max(-math.cos(a), 0), max(math.cos(a), 0), 0.0])
            q.append(pg.critics(feats, act, transformed=True, frame=frame)[:, 0])
    q = torch.stack(q, 1)[keep]
    best = angles[q.argmax(1)]
    cos = best.cos() * pursuit[keep, 0] + best.sin() * pursuit[keep, 1]
    return (float(actor_cos.mean()), float(cos.mean()),
            float((q.max(1).values - q.min(1).values).median()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="1v2")
    ap.add_argument("--preset", default="2v3")
    ap.add_argument("--freeze", type=int, default=20, help="generations with the actor frozen")
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = build_config(args.preset, args.case, ["net.sort_intruders=true", "net.polar_inputs=true",
                                                "train.method=maddpg", "train.test_every=10",
                                                *args.sets])
    env = MRPE(cfg.scene, "cpu")
    team, mse = imitate(cfg, True, True, *demonstrations(cfg, env, "greedy", 1500), 8000, 0,
                        ego=cfg.net.ego_frame)
    trainer = Trainer(cfg, torch.device("cpu"))
    trainer.pg.actor.load_flat(team.flat())
    trainer.pg.actor_target.load_flat(team.flat())
    lr = trainer.pg.actor_opt.param_groups[0]["lr"]
    sr, _, damaged = trainer.test()
    print(f"# {args.case}, --set {' '.join(args.sets) or '(none)'}; imitation MSE {mse:.4f}; "
          f"actor frozen for {args.freeze} generations; {args.threads} thread(s)")
    print("| generation | actor | test SR | damaged per test episode | critic loss | "
          "actor cosine | critic cosine | Q spread |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| 0 | imitation | {sr:.0%} | {damaged:.2f} | | | | |", flush=True)
    for g in range(args.generations):
        for group in trainer.pg.actor_opt.param_groups:
            group["lr"] = 0.0 if g < args.freeze else lr
        row = trainer.step()
        if trainer.generation % 10 == 0:
            state = "frozen" if g < args.freeze else "training"
            actor_cos, critic_cos, spread = pursuit_cosines(trainer)
            print(f"| {trainer.generation} | {state} | {row['test_success_rate']:.0%} | "
                  f"{row['test_damaged']:.2f} | {row['critic_loss']:.3f} | {actor_cos:.2f} | "
                  f"{critic_cos:.2f} | {spread:.2f} |", flush=True)


if __name__ == "__main__":
    main()
