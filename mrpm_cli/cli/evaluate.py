"""`mrpm evaluate`: play held-out episodes with a trained run's best team or with scripted
defenders, and report them."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from .. import rng
from ..config import ConfigError, with_eval
from ..device import batch_workers
from ..errors import echo
from ..evaluation import Summary, evaluate_into, paired_test, scripted_policy
from ..names import SCRIPTED
from ..paths import check_path, check_writable
from ..progress import stderr
from ..runs.h5 import read_table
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
    paired: Annotated[Optional[Path], typer.Option("--paired", metavar="DIR", help="An earlier evaluation's folder (or its eval.h5) of the same episodes (same --episodes and --seed, e.g. a --baseline assign): also print the paired SR difference and McNemar's exact test against it.")] = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Play N held-out episodes (seeds disjoint from training) with a trained run's best team
    or with scripted defenders; print the success rate with its 95 % Wilson interval and the
    mean outcomes, and write every episode to eval.h5 in the run folder. A run trained with
    the entity encoder also plays other team sizes (--case): defender k flies the run's
    actor k mod its n_def. With another case or --set fields (e.g. --set
    scene.evasion_gain=3) the episodes go to a folder of their own (runs/eval-RUN-CASE-sSEED
    with the fields appended), the run's own evaluation stays as it is."""
    if (run is None) == (baseline is None):
        raise ConfigError("give either a RUN folder or --baseline NAME")
    if out is not None:
        out = check_path(out, "--out")
    other = read_paired(paired) if paired is not None else None  # before the slow part
    dev = setup_compute(device, threads)
    suffix = set_suffix(overrides)  # the default folder's name part for changed fields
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
        if folder is None and (suffix or cfg.scene.case != load_run_config(run).scene.case):
            # another case or a changed field: the episodes go to a folder of their own,
            # the run (and its own held-out eval.h5) stays as it is
            folder = runs_dir() / f"eval-{run.name}-{cfg.scene.case}-s{seed}{suffix}"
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
        folder = out or runs_dir() / f"eval-{baseline}-{cfg.scene.case}-s{seed}{suffix}"
        scripted_policy(baseline, cfg)  # refused here (one line) if it cannot play this case

        def make_policy(env):  # a fresh one per batch worker: scripted policies remember
            return scripted_policy(baseline, cfg)
    # --episodes and --seed are checked (and recorded) as eval.episodes and eval.seed
    cfg = with_eval(cfg, episodes, seed)
    n = cfg.eval.episodes
    if other is not None and not np.array_equal(other["seed"], rng.eval_seeds(seed, 0, n).numpy()):
        raise ConfigError(f"--paired: {echo(paired)} played other episodes (give the same "
                          f"--episodes and --seed)")
    workers = batch_workers(dev)  # --threads batches at once, one thread each
    if folder is None:  # into the training run itself: eval.h5 only, its records stay
        report = evaluate_into(run, cfg, make_policy, name, n, seed, dev, quiet, workers)
    else:
        with claim_folder(folder, kind) as folder:
            report = evaluate_into(folder, cfg, make_policy, name, n, seed, dev, quiet, workers)
            write_records(folder, cfg, kind)
    if other is not None:
        report["paired"] = paired_against(folder or run, other)
    if as_json:
        emit_json(report)
    else:
        print_summary(Summary(**{k: report[k] for k in Summary.__dataclass_fields__}),
                      f"{name} on {cfg.scene.case}, {n} episodes, seed {seed}")
        stderr.print(f"episodes written to {report['eval_file']} ({report['seconds']:.1f} s)")
        if other is not None:
            p = report["paired"]
            print(f"paired with {paired}: {p['a_only']} episodes won here alone, "
                  f"{p['b_only']} there alone; SR difference {p['difference']:+.2%} (95 % CI "
                  f"{p['ci_low']:+.2%} to {p['ci_high']:+.2%}), McNemar p = {p['p_value']:.3g}")


def set_suffix(overrides) -> str:
    """The default folder name's part for ``--set`` fields that change what is played:
    ``scene.evasion_gain=1`` -> ``-evasion_gain-1`` (characters other than letters, digits,
    ``.`` and ``_`` as ``_``); ``eval.`` fields (how the same episodes are batched) add none."""
    parts = []
    for assignment in overrides or ():
        key, _, value = assignment.partition("=")
        if not key.strip().startswith("eval."):
            parts += [key.rpartition(".")[2], value]
    return "".join("-" + re.sub(r"[^A-Za-z0-9._]+", "_", part) for part in parts)


def read_paired(path: Path) -> dict:
    """The seeds and successes of the evaluation at ``path`` (a folder or its eval.h5)."""
    path = check_path(path, "--paired")
    file = path / "eval.h5" if path.is_dir() else path
    if not file.is_file():
        raise ConfigError(f"--paired: no evaluation at {echo(path)} (no eval.h5)")
    try:
        cols, _ = read_table(file)
        return {"seed": cols["seed"], "success": cols["success"]}
    except (OSError, KeyError):
        raise ConfigError(f"--paired: {echo(file)} is not an evaluation file") from None


def paired_against(folder: Path, other: dict) -> dict:
    """This evaluation (``folder``'s eval.h5) against ``other`` on the same episodes."""
    cols, _ = read_table(Path(folder) / "eval.h5")  # its episodes: checked before playing
    return paired_test(cols["success"], other["success"]).to_dict()


def print_summary(s: Summary, title: str) -> None:
    table = Table(title=title, show_header=False)
    table.add_row("success rate", f"{s.success_rate:.2%}  (95 % CI {s.ci_low:.2%} - {s.ci_high:.2%})")
    table.add_row("mean damaged intruders", f"{s.mean_damaged_intruders:.3f}")
    table.add_row("mean surviving defenders", f"{s.mean_surviving_defenders:.3f}")
    table.add_row("mean completion time T_c", f"{s.mean_completion_time:.2f} s")
    table.add_row("mean team fitness F_T", f"{s.mean_team_fitness:.1f}")
    table.add_row("mean team reward R_T", f"{s.mean_team_reward:.2f}")
    Console().print(table)
