"""Choose `assign`'s default and `lookahead`'s variant set for a case, on training episodes.

    python benchmarks/cover.py --case 2v3 --candidates 40 --episodes 2000 \
        --check-episodes 4000 --threads 1 --write presets/scripted/2v3.yaml

1. Draws ``--candidates`` settings of `assign` at random (``--draw-seed``) from the grid
   below, beside `assign`'s current settings for the case and the settings listed in
   ``KNOWN``, and plays each on ``--episodes`` training episodes (run seed ``--seed``,
   episodes 0..E-1): every one on the first ``--screen``, those within 3 points of the
   current settings there on all, the others only where the default (step 2) loses.
2. The best single setting there is played beside the current one on ``--check-episodes``
   other training episodes (E..E+C-1); it becomes `assign`'s default when its SR beats the
   current one's by more than both 95 % intervals (each SR outside the other's Wilson
   interval).
3. Greedy cover: `assign`'s default first, then each time the candidate that wins the most
   episodes not yet won, up to ``--max-variants`` or until none adds an episode.

Prints every candidate's SR, the check and the cover curve (SR against the number of
variants); with ``--write`` writes the settings file (`assign:` and `lookahead.variants:`,
this command in its header). With ``--json`` prints the same as JSON. Evaluation seeds are
never played: the set is judged on held-out episodes by `mrpm evaluate --baseline
lookahead`.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path

import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mrpm_cli import rng  # noqa: E402
from mrpm_cli.config import build_config  # noqa: E402
from mrpm_cli.evaluation import wilson_interval  # noqa: E402
from mrpm_cli.paths import atomic_write  # noqa: E402
from mrpm_cli.policies.assign import Assign  # noqa: E402
from mrpm_cli.policies.settings import load_settings  # noqa: E402
from mrpm_cli.scene import MRPE  # noqa: E402
from mrpm_cli.scene.rollout import play  # noqa: E402

# The settings drawn, each uniformly from its values (the scoring and modes of the plan,
# and the controller's).
GRID = {
    "slack_cap": [2.0, 4.0, 8.0, 16.0],
    "makespan_weight": [0.0, 0.05, 0.1, 0.2, 0.4],
    "total_weight": [0.0, 0.05, 0.1, 0.2],
    "keep_bonus": [0.0, 0.5, 1.0, 2.0],
    "near_dist": [15.0, 25.0, 40.0],
    "approach_speeds": [[12.0], [9.0, 12.0], [6.0, 9.0, 12.0]],
    "hold_radii": [[], [40.0], [25.0, 40.0, 55.0], [30.0, 50.0], [20.0, 35.0, 50.0, 65.0]],
    "strike_dist": [12.0, 17.0, 22.0],
    "guidance": ["pursuit", "zem"],
    "idle": ["chase", "guard"],
    "avoid_dist": [4.0, 6.0, 9.0],
}
# Settings reported to do well on 2v3 training episodes (the issue "The scene's ceiling").
KNOWN = [{"slack_cap": 16.0, "makespan_weight": 0.1, "total_weight": 0.1, "keep_bonus": 1.0,
          "hold_radii": [40.0]},
         {"slack_cap": 16.0, "makespan_weight": 0.05, "total_weight": 0.1, "keep_bonus": 1.0,
          "hold_radii": [40.0]}]


def candidates(current: dict, count: int, draw_seed: int) -> list[dict]:
    """`assign`'s current settings, KNOWN, then ``count`` random draws (full settings over
    the code's defaults, no duplicates)."""
    draw = random.Random(draw_seed)
    out = [dict(current)] + [{**current, **k} for k in KNOWN]
    seen = {json.dumps(c, sort_keys=True) for c in out}
    while len(out) < count + 1 + len(KNOWN):
        c = {k: draw.choice(v) for k, v in GRID.items()}
        key = json.dumps(c, sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append(c)
    return out


def wins(env: MRPE, settings: dict, seeds: torch.Tensor, batch: int) -> torch.Tensor:
    """Which of the episodes ``seeds`` `assign` with ``settings`` wins (bool)."""
    from mrpm_cli.config import RewardConfig

    policy = Assign(env.cfg, **settings)
    parts = [play(env, policy, seeds[i:i + batch], RewardConfig(), compact=True).success
             for i in range(0, seeds.shape[0], batch)]
    return torch.cat(parts)


def screen_candidates(env: MRPE, cands: list[dict], seeds: torch.Tensor, screen: int,
                      batch: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Every candidate on the first ``screen`` episodes, and those within 3 points of the
    first candidate's SR there on all the others too: the wins (C, E), False where not
    played, and which candidates played all (C,)."""
    head, tail = seeds[:screen], seeds[screen:]
    won = torch.zeros(len(cands), seeds.shape[0], dtype=torch.bool)
    full = torch.zeros(len(cands), dtype=torch.bool)
    for i, c in enumerate(cands):
        won[i, :screen] = wins(env, c, head, batch)
        if i == 0 or float(won[i, :screen].float().mean()) >= float(
                won[0, :screen].float().mean()) - 0.03:
            won[i, screen:] = wins(env, c, tail, batch)
            full[i] = True
    return won, full


def fill_losses(env: MRPE, cands: list[dict], seeds: torch.Tensor, won: torch.Tensor,
                full: torch.Tensor, first: int, batch: int) -> None:
    """The candidates not played on every episode, on the episodes candidate ``first``
    loses (all that the cover needs), in place."""
    lost = (~won[first]).nonzero()[:, 0]
    for i in (~full).nonzero()[:, 0].tolist():
        todo = lost[~won[i, lost]] if lost.numel() else lost
        if todo.numel():
            won[i, todo] = wins(env, cands[i], seeds[todo], batch)


def greedy_cover(won: torch.Tensor, first: int, max_variants: int) -> list[int]:
    """Indices into the candidates: ``first``, then each time the one winning the most
    episodes not yet won, while one adds any."""
    chosen = [first]
    covered = won[first].clone()
    while len(chosen) < max_variants:
        gain = (won & ~covered).sum(1)
        best = int(gain.argmax())
        if int(gain[best]) == 0:
            break
        chosen.append(best)
        covered |= won[best]
    return chosen


def beats(k_new: int, k_old: int, n: int) -> bool:
    """Whether k_new wins of n beat k_old by more than both 95 % intervals: each SR lies
    outside the other's Wilson interval."""
    return k_new / n > wilson_interval(k_old, n)[1] and k_old / n < wilson_interval(k_new, n)[0]


def sr_text(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k / n:.2%} ({lo:.2%}-{hi:.2%})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="2v3")
    ap.add_argument("--candidates", type=int, default=40)
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--check-episodes", type=int, default=4000)
    ap.add_argument("--screen", type=int, default=500,
                    help="episodes every candidate plays before the weak ones are dropped")
    ap.add_argument("--max-variants", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0, help="training run seed of the episodes")
    ap.add_argument("--draw-seed", type=int, default=0)
    ap.add_argument("--batch", type=int, default=8192)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    cfg = build_config(args.case, case=args.case)
    env = MRPE(cfg.scene, torch.device("cpu"))
    current = load_settings(cfg)["assign"]
    cands = candidates(current, args.candidates, args.draw_seed)
    seeds = rng.train_seeds(args.seed, 0, args.episodes)
    won, full = screen_candidates(env, cands, seeds, args.screen, args.batch)
    n = args.episodes
    rates = torch.where(full, won.float().mean(1), won[:, :args.screen].float().mean(1))
    best = int(torch.where(full, rates, torch.full_like(rates, -1.0)).argmax())
    check_seeds = rng.train_seeds(args.seed, n, args.check_episodes)
    m = args.check_episodes
    k_cur = int(wins(env, cands[0], check_seeds, args.batch).sum())
    k_best = k_cur if best == 0 else int(wins(env, cands[best], check_seeds, args.batch).sum())
    adopt = best != 0 and beats(k_best, k_cur, m)
    default = best if adopt else 0
    fill_losses(env, cands, seeds, won, full, default, args.batch)
    chosen = greedy_cover(won, default, args.max_variants)
    curve = [float(won[chosen[:i + 1]].any(0).float().mean()) for i in range(len(chosen))]
    assign = cands[default]
    variants = [_over(assign, cands[i]) for i in chosen]
    report = {"case": args.case, "episodes": n, "check_episodes": m, "seed": args.seed,
              "candidates": [{"settings": c, "sr": float(r), "episodes": n if f else args.screen}
                             for c, r, f in zip(cands, rates, full)],
              "best_single": best, "check": {"current": k_cur / m, "best": k_best / m,
                                             "adopted": adopt},
              "cover": [{"index": i, "sr": s} for i, s in zip(chosen, curve)],
              "threads": torch.get_num_threads(),
              "seconds": round(time.perf_counter() - t0, 1)}
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(f"{args.case}: {len(cands)} candidates on {n} training episodes "
              f"(run seed {args.seed}), {torch.get_num_threads()} thread(s)")
        for i, (c, r, f) in enumerate(zip(cands, rates, full)):
            on = "" if f else f" (first {args.screen} only)"
            print(f"  [{i:2d}] {float(r):7.2%}{on}  {json.dumps(c)}")
        print(f"best single: [{best}]; on {m} other training episodes: current "
              f"{sr_text(k_cur, m)}, best {sr_text(k_best, m)} -> "
              f"{'adopted' if adopt else 'current kept'}")
        print("cover (variants: SR on the selection episodes):")
        for j, (i, s) in enumerate(zip(chosen, curve)):
            print(f"  {j + 1}: [{i:2d}] {s:.2%}")
        print(f"{report['seconds']:.0f} s")
    if args.write is not None:
        command = "python benchmarks/cover.py " + " ".join(sys.argv[1:])
        text = (f"# Scripted defenders' settings for {args.case} (policies/settings.py), chosen on\n"
                f"# training episodes by\n#   {command}\n"
                f"# assign: the best single setting when it beat the previous default on other\n"
                f"# training episodes by more than both 95 % intervals; lookahead.variants: the\n"
                f"# greedy cover, each over assign's settings. Selection SR of the first k\n"
                f"# variants: {', '.join(f'{s:.2%}' for s in curve)}\n")
        text += yaml.dump({"assign": assign, "lookahead": {"variants": variants}},
                          Dumper=_NoAliases, sort_keys=False, default_flow_style=None)
        with atomic_write(args.write) as tmp:
            Path(tmp).write_text(text)


class _NoAliases(yaml.SafeDumper):
    """Every list written out in full (no &anchors for lists that the draws share)."""

    def ignore_aliases(self, data):
        return True


def _over(base: dict, settings: dict) -> dict:
    """``settings`` as a variant over ``base``: the keys where it differs, with the code's
    default for keys ``base`` sets and it does not."""
    import inspect

    defaults = {k: p.default for k, p in inspect.signature(Assign.__init__).parameters.items()}
    out = {}
    for k in sorted(set(base) | set(settings)):
        v = settings.get(k, defaults[k])
        v = list(v) if isinstance(v, tuple) else v
        b = base.get(k, defaults[k])
        b = list(b) if isinstance(b, tuple) else b
        if v != b:
            out[k] = v
    return out


if __name__ == "__main__":
    main()
