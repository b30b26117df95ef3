"""`mrpm evaluate`: play held-out episodes with a scripted defender and report them."""

from __future__ import annotations

import time
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table

from ..config import ConfigError
from ..evaluation import Summary, evaluate_policy
from ..policies.scripted import SCRIPTED, make_scripted
from ..runs.folder import prepare_run_folder, runs_dir
from ..runs.h5 import write_atomic_table
from .options import (Case, Device, Json, Out, Preset, Quiet, Seed, Set, Threads, emit_json,
                      load_config, setup_compute)


def evaluate(
    baseline: Annotated[str, typer.Option("--baseline", help=f"Scripted defenders: {', '.join(SCRIPTED)}.")],
    case: Case = None,
    preset: Preset = None,
    overrides: Set = None,
    episodes: Annotated[Optional[int], typer.Option("--episodes", "-n", min=1, help="Episodes to play (default: the preset's eval.episodes).")] = None,
    seed: Seed = 0,
    device: Device = "cpu",
    threads: Threads = None,
    out: Out = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Play N held-out episodes with scripted defenders; print the success rate with its 95 %
    Wilson interval and the mean outcomes, and write every episode to eval.h5 in a run folder."""
    if baseline not in SCRIPTED:
        raise ConfigError(f"unknown baseline '{baseline}' (known: {', '.join(SCRIPTED)})")
    cfg = load_config(preset, case, overrides)
    n = episodes or cfg.eval.episodes
    dev = setup_compute(device, threads)
    folder = out or runs_dir() / f"eval-{baseline}-{cfg.scene.case}-s{seed}"
    prepare_run_folder(folder, cfg, kind="evaluate-baseline")
    t0 = time.perf_counter()
    summary, cols = evaluate_policy(cfg, lambda env: make_scripted(baseline, cfg.scene), n, seed,
                                    dev, quiet, label=f"{baseline} {cfg.scene.case}")
    seconds = time.perf_counter() - t0
    path = write_atomic_table(folder / "eval.h5", cols, {
        "policy": baseline, "case": cfg.scene.case, "seed": seed, "episodes": n,
        "seconds": seconds})
    report = {"policy": baseline, "case": cfg.scene.case, **summary.to_dict(),
              "seconds": round(seconds, 3), "eval_file": str(path)}
    if as_json:
        emit_json(report)
    else:
        print_summary(summary, f"{baseline} on {cfg.scene.case}, {n} episodes, seed {seed}")
        Console(stderr=True).print(f"episodes written to {path} ({seconds:.1f} s)")


def print_summary(s: Summary, title: str) -> None:
    table = Table(title=title, show_header=False)
    table.add_row("success rate", f"{s.success_rate:.2%}  (95 % CI {s.ci_low:.2%} - {s.ci_high:.2%})")
    table.add_row("mean damaged intruders", f"{s.mean_damaged_intruders:.3f}")
    table.add_row("mean surviving defenders", f"{s.mean_surviving_defenders:.3f}")
    table.add_row("mean completion time T_c", f"{s.mean_completion_time:.2f} s")
    table.add_row("mean team fitness F_T", f"{s.mean_team_fitness:.1f}")
    table.add_row("mean team reward R_T", f"{s.mean_team_reward:.2f}")
    Console().print(table)
