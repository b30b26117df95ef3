"""`mrpm evaluate`: play held-out episodes with a trained run's best team or with scripted
defenders, and report them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table

from ..config import ConfigError, with_eval
from ..errors import echo
from ..evaluation import Summary, evaluate_into, scripted_policy
from ..names import SCRIPTED
from ..paths import check_path, check_writable
from ..progress import stderr
from ..runs.folder import check_claim, claim_folder, runs_dir, write_records
from ..runs.training import best_team_policy, load_run_config
from .options import (Case, Device, Json, Out, Preset, Quiet, Seed, Set, Threads, emit_json,
                      load_config, setup_compute)


def evaluate(
    run: Annotated[Optional[Path], typer.Argument(metavar="[RUN]", help="A training run folder: evaluate its best team x* (noise-free).")] = None,
    baseline: Annotated[Optional[str], typer.Option("--baseline", help=f"Scripted defenders instead of a run: {', '.join(SCRIPTED)}.")] = None,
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
    """Play N held-out episodes (seeds disjoint from training) with a trained run's best team
    or with scripted defenders; print the success rate with its 95 % Wilson interval and the
    mean outcomes, and write every episode to eval.h5 in the run folder. A run trained with
    the entity encoder also plays other team sizes (--case): defender k flies the run's
    actor k mod its n_def, and the episodes go to a folder of their own."""
    if (run is None) == (baseline is None):
        raise ConfigError("give either a RUN folder or --baseline NAME")
    if out is not None:
        out = check_path(out, "--out")
    dev = setup_compute(device, threads)
    if run is not None:
        if preset is not None:
            raise ConfigError("a RUN is evaluated in its own scene: --preset does not apply "
                              "(use --case for other team sizes, --set to change a field)")
        run = check_path(run, "RUN")
        if out is not None and out.resolve() == run.resolve():
            out = None  # the run's own folder, as without --out
        if out is not None:
            check_claim(out, "evaluate-run")  # before the (slow) loading of the run
        cfg, policy = best_team_policy(run, dev, overrides or (), case)
        name, folder, kind = run.name, out, "evaluate-run"
        if folder is None and cfg.scene.case != load_run_config(run).scene.case:
            # another case: its episodes go to a folder of their own, the run stays as it is
            folder = runs_dir() / f"eval-{run.name}-{cfg.scene.case}-s{seed}"
            check_claim(folder, kind)
        if folder is None:
            check_writable(run, "run folder")  # eval.h5 goes into it

        def make_policy(env):
            return policy
    else:
        if baseline not in SCRIPTED:
            raise ConfigError(f"unknown baseline '{echo(baseline)}' (known: {', '.join(SCRIPTED)})")
        cfg = load_config(preset, case, overrides)
        name, kind = baseline, "evaluate-baseline"
        folder = out or runs_dir() / f"eval-{baseline}-{cfg.scene.case}-s{seed}"
        scripted = scripted_policy(baseline, cfg)  # built once, played once

        def make_policy(env):
            return scripted
    # --episodes and --seed are checked (and recorded) as eval.episodes and eval.seed
    cfg = with_eval(cfg, episodes, seed)
    n = cfg.eval.episodes
    if folder is None:  # into the training run itself: eval.h5 only, its records stay
        report = evaluate_into(run, cfg, make_policy, name, n, seed, dev, quiet)
    else:
        with claim_folder(folder, kind) as folder:
            report = evaluate_into(folder, cfg, make_policy, name, n, seed, dev, quiet)
            write_records(folder, cfg, kind)
    if as_json:
        emit_json(report)
    else:
        print_summary(Summary(**{k: report[k] for k in Summary.__dataclass_fields__}),
                      f"{name} on {cfg.scene.case}, {n} episodes, seed {seed}")
        stderr.print(f"episodes written to {report['eval_file']} ({report['seconds']:.1f} s)")


def print_summary(s: Summary, title: str) -> None:
    table = Table(title=title, show_header=False)
    table.add_row("success rate", f"{s.success_rate:.2%}  (95 % CI {s.ci_low:.2%} - {s.ci_high:.2%})")
    table.add_row("mean damaged intruders", f"{s.mean_damaged_intruders:.3f}")
    table.add_row("mean surviving defenders", f"{s.mean_surviving_defenders:.3f}")
    table.add_row("mean completion time T_c", f"{s.mean_completion_time:.2f} s")
    table.add_row("mean team fitness F_T", f"{s.mean_team_fitness:.1f}")
    table.add_row("mean team reward R_T", f"{s.mean_team_reward:.2f}")
    Console().print(table)
