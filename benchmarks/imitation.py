"""Can the actor network represent a scripted policy? Behaviour cloning of greedy or assign.

    python benchmarks/imitation.py [--case 2v3] [--teacher greedy] [--episodes 1500]
                                   [--steps 8000] [--preset 2v3] [--set net.actor_width=128]
                                   [--rows sorted+polar+ego] [--threads 1]

A diagnostic, not a learner: it plays the teacher (`greedy`: lead pursuit of the nearest
intruder) on training seeds, fits one actor of the preset's shape (``net.layers``,
``net.actor_width``) to its actions by mean-squared error (Adam, lr 1e-3, batches of 1024
defender steps), gives that actor to every defender and plays held-out evaluation seeds.
One row per input transform (policies/features.py; ``net.velocity_commands`` from the
preset applies to the ego row), plus the teacher itself. If an actor cannot even imitate
greedy from its inputs, no learner that trains it through those inputs will beat greedy.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import torch

from mrpm_cli import rng
from mrpm_cli.config import build_config
from mrpm_cli.policies.features import ObservationFeatures
from mrpm_cli.policies.networks import TeamActors, team_policy
from mrpm_cli.policies.scripted import make_scripted
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play

INPUTS = {  # row name -> (sort_intruders, polar_inputs, ego_frame); rel_pos_scale from the preset
    "raw": (False, False, False),
    "sorted": (True, False, False),
    "polar": (False, True, False),
    "sorted+polar": (True, True, False),
    "sorted+polar+ego": (True, True, True),
}


def imitate(cfg, sort: bool, polar: bool, states, actions, steps: int, seed: int,
            ego: bool = False):
    """Fit one actor to (states, actions); return it as a team (every slot the same) and
    the final mean-squared error."""
    scene = cfg.scene
    net = dataclasses.replace(cfg.net, sort_intruders=sort, polar_inputs=polar, ego_frame=ego,
                              velocity_commands=cfg.net.velocity_commands and ego)
    feats = ObservationFeatures.from_config(scene, net)
    gen = torch.Generator().manual_seed(seed)
    actor = TeamActors(1, 1, scene.obs_dim, net.layers, net.actor_width, generator=gen,
                       features=feats)
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    for _ in range(steps):
        i = torch.randint(0, len(states), (1024,), generator=gen)
        loss = (actor(states[i].view(1, -1, 1, scene.obs_dim))[0, :, 0] - actions[i]).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    team = TeamActors(1, scene.n_def, scene.obs_dim, net.layers, net.actor_width, features=feats)
    team.load_flat(actor.flat().repeat(1, scene.n_def))
    return team, loss.item()


def demonstrations(cfg, env: MRPE, teacher: str, episodes: int):
    """(states, actions) of every running defender step of ``teacher`` on training seeds."""
    demo = play(env, make_scripted(teacher, cfg.scene), rng.train_seeds(0, 0, episodes),
                cfg.reward, record=True).record
    alive = demo.running[:, :-1, :cfg.scene.n_def]
    return demo.obs[:, :-1][alive], demo.actions[alive]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="2v3")
    ap.add_argument("--preset", default="2v3")
    ap.add_argument("--teacher", default="greedy", choices=("greedy", "assign"))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override one preset field (repeatable)")
    ap.add_argument("--rows", default=",".join(INPUTS), help="input transforms to fit, "
                    f"comma-separated (default: all of {', '.join(INPUTS)})")
    ap.add_argument("--episodes", type=int, default=1500, help="teacher episodes to imitate")
    ap.add_argument("--eval-episodes", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=8000, help="Adam steps per row")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rows = args.rows.split(",")
    if unknown := [r for r in rows if r not in INPUTS]:
        ap.error(f"unknown row {unknown[0]!r} (known: {', '.join(INPUTS)})")
    cfg = build_config(args.preset, args.case, args.set)
    env = MRPE(cfg.scene, "cpu")
    teacher = make_scripted(args.teacher, cfg.scene)
    states, actions = demonstrations(cfg, env, args.teacher, args.episodes)
    held_out = rng.eval_seeds(0, 0, args.eval_episodes)
    print(f"# {args.case}, preset {args.preset} (layers {cfg.net.layers}, width "
          f"{cfg.net.actor_width}, rel_pos_scale {cfg.net.rel_pos_scale}, velocity_commands "
          f"{cfg.net.velocity_commands}), {len(states)} {args.teacher} defender steps from "
          f"{args.episodes} training episodes, {args.steps} Adam steps, {args.eval_episodes} "
          f"held-out episodes, {args.threads} thread(s)")
    print("| inputs | final MSE | SR | damaged intruders | surviving defenders | fit s |")
    print("|---|---|---|---|---|---|")
    for name in rows:
        sort, polar, ego = INPUTS[name]
        t0 = time.perf_counter()
        team, mse = imitate(cfg, sort, polar, states, actions, args.steps, seed=0, ego=ego)
        fit = time.perf_counter() - t0
        r = play(env, team_policy(team, 0), held_out, cfg.reward)
        print(f"| {name} | {mse:.4f} | {r.success.float().mean():.1%} | "
              f"{r.damaged_intruders.float().mean():.2f} | "
              f"{r.surviving_defenders.float().mean():.2f} | {fit:.0f} |", flush=True)
    r = play(env, teacher, held_out, cfg.reward)
    print(f"| {args.teacher} itself | | {r.success.float().mean():.1%} | "
          f"{r.damaged_intruders.float().mean():.2f} | {r.surviving_defenders.float().mean():.2f} | |")


if __name__ == "__main__":
    main()
