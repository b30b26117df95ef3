"""`mrpm tune`: hyperparameter search with Optuna (TPE, median pruner); each trial an
ordinary run folder, the study resumable from its storage."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Optional

import typer
import yaml

from ..config import ConfigError
from ..errors import echo
from ..names import METHODS
from ..paths import check_path
from .options import Case, Device, Json, Preset, Quiet, Set, emit_json


def tune(
    case: Case = None,
    method: Annotated[Optional[str], typer.Option("--method", help=f"Learner to tune ({', '.join(METHODS)}). Default: the preset's train.method.")] = None,
    space: Annotated[Path, typer.Option("--space", metavar="FILE.yaml", help="Search space: a YAML mapping from section.key to a list of choices or to {low: L, high: H[, log: true]}.")] = ...,
    trials: Annotated[int, typer.Option("--trials", min=1, help="Finished trials (complete or pruned) the study should hold; run again with more to extend it.")] = ...,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Trials at once, one process each (same study and storage).")] = 1,
    storage: Annotated[Optional[str], typer.Option("--storage", metavar="URL", help="Optuna storage, e.g. sqlite:///tune.db (default: sqlite in the tune folder, study.db). The study resumes from it.")] = None,
    objective: Annotated[str, typer.Option("--objective", metavar="success_rate|fitness", help="What the pruner and the study read: the test success rate, or the mean test fitness F_T (for budgets where SR does not move yet). Reported every train.test_every generations.")] = "success_rate",
    sampler: Annotated[str, typer.Option("--sampler", metavar="tpe|random", help="Optuna sampler.")] = "tpe",
    seed: Annotated[int, typer.Option("--seed", min=0, help="The sampler's seed (the trials' training seed is the preset's train.seed, or --set train.seed=S).")] = 0,
    startup: Annotated[int, typer.Option("--startup-trials", min=0, help="Trials sampled at random, and never pruned, before TPE and the median pruner start.")] = 5,
    preset: Preset = None,
    overrides: Set = None,
    out: Annotated[Optional[Path], typer.Option("--out", metavar="DIR", help="Tune folder (default: $MRPM_RUNS_DIR or runs/, then tune-<case>-<method>-<preset>). Run again to resume.")] = None,
    device: Device = "cpu",
    threads: Annotated[Optional[int], typer.Option("--threads", min=1, help="torch threads per trial (default: cores / --jobs).")] = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Search hyperparameters with Optuna: sample settings from --space (TPE by default),
    train each trial as a run folder in DIR/runs/, stop a trial whose test curve falls
    below the median of earlier trials (median pruner, every train.test_every generations),
    and write trials.md, trials.csv and best.yaml (a preset for mrpm train --preset). Tuning
    plays training and test episodes of the training seed only, never evaluation episodes."""
    from ..runs.checkpoint import list_checkpoints
    from ..runs.folder import TUNE, claim_folder, runs_dir, write_text_atomic
    from ..tune import OBJECTIVES, SAMPLERS, TuneSpec, load_space, optuna_module, run_study

    optuna_module()
    if objective not in OBJECTIVES:
        raise ConfigError(f"unknown objective {echo(repr(objective))} (known: "
                          f"{', '.join(OBJECTIVES)})")
    if sampler not in SAMPLERS:
        raise ConfigError(f"unknown sampler {echo(repr(sampler))} (known: {', '.join(SAMPLERS)})")
    if method is not None and method.strip() not in METHODS:
        raise ConfigError(f"unknown method {echo(repr(method))} (known: {', '.join(METHODS)})")
    sets = tuple(overrides or ())
    spec = TuneSpec(case, method and method.strip(), preset, sets, str(space), trials,
                    objective, sampler, seed, startup, "", "")
    base = spec.config()
    load_space(space, base)  # bad space: one line, before anything is written
    preset_name = Path(preset).stem if preset else "default"
    tune_dir = check_path(out, "--out") if out is not None else (
        runs_dir() / f"tune-{base.scene.case}-{base.train.method}-{preset_name}")
    url = storage or f"sqlite:///{(tune_dir / 'study.db').resolve()}"
    if not url.strip() or "://" not in url:
        raise ConfigError(f"--storage {echo(repr(url))} is not a database URL such as "
                          f"sqlite:///tune.db")
    spec = TuneSpec(**{**spec.__dict__, "storage": url, "study": tune_dir.name,
                       "space": str(Path(space).resolve())})
    runs = tune_dir / "runs"
    with claim_folder(tune_dir, "tune", keep=lambda: runs.is_dir() and any(
            list_checkpoints(r) for r in runs.iterdir())):
        _check_same_study(tune_dir / TUNE, spec)
        write_text_atomic(tune_dir / TUNE, yaml.safe_dump(
            {k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.__dict__.items()},
            sort_keys=False))
        cores = os.cpu_count() or 1
        summary = run_study(spec, tune_dir, device, jobs, threads or max(1, cores // jobs))
    if as_json:
        emit_json(summary)
    else:
        if not quiet:
            typer.echo((tune_dir / "trials.md").read_text(), err=True)
        summary.pop("rows")
        typer.echo(yaml.safe_dump(summary, sort_keys=False).rstrip())


SAME = ("case", "method", "preset", "sets", "objective", "study")


def _check_same_study(path: Path, spec) -> None:
    """A tune folder holds one study: refuse to resume it with other settings."""
    try:
        stored = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        return
    except Exception:
        raise ConfigError(f"{echo(path)} is not readable YAML") from None
    now = {k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.__dict__.items()}
    differ = [k for k in SAME if not isinstance(stored, dict) or stored.get(k) != now[k]]
    if differ:
        raise ConfigError(f"{echo(path.parent)} holds a study with other settings "
                          f"({', '.join(differ)}): choose another --out")
