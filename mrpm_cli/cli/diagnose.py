"""`mrpm diagnose ...`: measurements that explain a result rather than produce one."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import ConfigError
from ..policies.scripted import SCRIPTED
from .options import (Case, Device, Json, Preset, Set, Threads, emit_json, load_config,
                      setup_compute)

diagnose_app = typer.Typer(
    name="diagnose", no_args_is_help=True, add_completion=False, rich_markup_mode=None,
    help="Diagnostics: how trained runs and scripted defenders fail.")


@diagnose_app.command("failures")
def failures(
    runs: Annotated[Optional[list[Path]], typer.Argument(metavar="[RUN]...", help="Training run folders: each one's best team x* (noise-free).")] = None,
    baselines: Annotated[str, typer.Option("--baseline", metavar="NAME[,NAME...]", help=f"Scripted defenders beside the runs ('' for none): {', '.join(SCRIPTED)}.")] = "assign,greedy",
    case: Case = None,
    preset: Preset = None,
    overrides: Set = None,
    episodes: Annotated[int, typer.Option("--episodes", "-n", min=1, help="Episodes per policy (all held in memory, every step).")] = 1000,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Training seed space the episodes are drawn from (diagnose on training episodes, report on held-out ones).")] = 1,
    device: Device = "cpu",
    threads: Threads = None,
    as_json: Json = False,
) -> None:
    """How episodes fail, per policy, on the same training episodes: SR, damaged and
    arrived intruders, how the interceptions split over the defenders, when the k-th
    intruder is done, how straight each defender pursues (and re-targets after its nearest
    intruder is done), and where the last intruder was when the others were done. Runs
    play in their own scene; the case is theirs unless --case is given (then they must
    match it)."""
    from .. import rng
    from ..diagnostics import failure_table
    from ..evaluation import scripted_policy
    from ..runs.training import best_team_policy, load_run_config
    from ..scene import MRPE

    runs = runs or []
    names = [b for b in baselines.split(",") if b]
    for name in names:
        if name not in SCRIPTED:
            raise ConfigError(f"unknown baseline '{name}' (known: {', '.join(SCRIPTED)})")
    if not runs and not names:
        raise ConfigError("give at least one RUN or --baseline NAME")
    if case is None and runs:
        first = load_run_config(runs[0]).scene
        case = f"{first.n_def}v{first.n_int}"
    cfg = load_config(preset, case, overrides)
    dev = setup_compute(device, threads)
    policies = {name: (cfg, scripted_policy(name, cfg)) for name in names}
    for run in runs:
        run_cfg, policy = best_team_policy(run, dev, overrides or ())
        if (run_cfg.scene.n_def, run_cfg.scene.n_int) != (cfg.scene.n_def, cfg.scene.n_int):
            raise ConfigError(f"{run} is a {run_cfg.scene.case} run, not {cfg.scene.case}")
        policies[str(run)] = (run_cfg, policy)
    seeds = rng.train_seeds(seed, 0, episodes, dev)
    tables = {name: failure_table(MRPE(pcfg.scene, dev), policy, seeds, pcfg.reward)
              for name, (pcfg, policy) in policies.items()}
    if as_json:
        emit_json({"case": cfg.scene.case, "episodes": episodes, "seed": seed,
                   "policies": tables})
        return
    print(f"{cfg.scene.case}, {episodes} training-seed episodes (seed space {seed})")
    for name, t in tables.items():
        print(f"\n{name}: SR {t['success']:.1%}, damaged {t['damaged']:.2f}, "
              f"arrived {t['arrived']:.2f}")
        print("  interceptions per defender:",
              ", ".join(f"{k}: {v}" for k, v in t["split"].items()))
        print("  median time the k-th intruder was done (s):", t["done_times"])
        print(f"  pursuit cosine (command vs direction to the nearest intruder): "
              f"{t['cos_all']:.2f} over all steps, {t['cos_after_loss']:.2f} in the 2 s after "
              f"the defender's nearest intruder was done")
        if t["last_intruder"] is not None:
            c, dn, df, left, en, ef = t["last_intruder"]
            print(f"  last intruder ({t['last_intruder_episodes']} episodes with one "
                  f"arrival): {c} from the centre when the others were done; nearest / "
                  f"farthest defender {dn} / {df} from it, {left} s left; {en} / {ef} as it "
                  f"arrived")
