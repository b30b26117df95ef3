"""Does MADDPG keep a policy that already intercepts? A diagnostic of the learning signal.

    python benchmarks/warm_start.py [--case 1v2] [--freeze 20] [--generations 40]
                                    [--set section.key=value ...] [--threads 1]

x_PG (and its target) starts as an actor that imitates `greedy` (benchmarks/imitation.py,
sorted+polar inputs), so it intercepts from the first generation. MADDPG then trains as
usual (`--method maddpg` of the preset, with `--set` overrides), except that for the first
`--freeze` generations the actor's learning rate is 0, so the critic learns first. The test
of x_PG every 10 generations shows whether the critic's gradient keeps, improves or undoes
interception. If it undoes it, the reward (through the critic) pays for something else.
"""

from __future__ import annotations

import argparse

import torch

from imitation import greedy_demonstrations, imitate
from mrpm_cli.config import build_config
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.scene import MRPE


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
    team, mse = imitate(cfg, True, True, *greedy_demonstrations(cfg, env, 1500), 8000, 0)
    trainer = Trainer(cfg, torch.device("cpu"))
    trainer.pg.actor.load_flat(team.flat())
    trainer.pg.actor_target.load_flat(team.flat())
    lr = trainer.pg.actor_opt.param_groups[0]["lr"]
    sr, _, damaged = trainer.test()
    print(f"# {args.case}, --set {' '.join(args.sets) or '(none)'}; imitation MSE {mse:.4f}; "
          f"actor frozen for {args.freeze} generations; {args.threads} thread(s)")
    print("| generation | actor | test SR | damaged per test episode | critic loss |")
    print("|---|---|---|---|---|")
    print(f"| 0 | imitation | {sr:.0%} | {damaged:.2f} | |", flush=True)
    for g in range(args.generations):
        for group in trainer.pg.actor_opt.param_groups:
            group["lr"] = 0.0 if g < args.freeze else lr
        row = trainer.step()
        if trainer.generation % 10 == 0:
            state = "frozen" if g < args.freeze else "training"
            print(f"| {trainer.generation} | {state} | {row['test_success_rate']:.0%} | "
                  f"{row['test_damaged']:.2f} | {row['critic_loss']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
