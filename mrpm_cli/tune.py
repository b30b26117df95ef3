"""``mrpm tune``: hyperparameter search with Optuna, rl-baselines3-zoo style.

A study samples settings from a search space (``load_space``) with TPE (or at random),
trains each trial as an ordinary run folder (``TUNE/runs/trial-NNNN``), and reports the
trial's test value, SR or fitness of the test episodes the trainer plays every
``train.test_every`` generations, to a median pruner, which stops a trial whose curve falls
below the median of the earlier trials at the same generation. A trial's value is that of
its x* at the end: ``best_test_success_rate`` or ``best_test_fitness``. Test episodes come
from the run's training seed space (``rng.train_seeds``); no trial plays an evaluation
episode.

Layout of ``TUNE/``: ``tune.yaml`` (what was asked), ``study.db`` (the Optuna storage,
unless ``--storage`` names another), ``runs/trial-NNNN/``, ``trials.md`` and ``trials.csv``
(every trial: state, value, settings, generations, folder) and ``best.yaml``, a preset of
the best trial's settings for ``mrpm train --preset``. Run the same command again to go on:
finished and pruned trials count toward ``--trials``; a trial that a killed study left
running is marked failed and queued again with its settings, and resumes its run folder
from its last checkpoint.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .config import Config, ConfigError, apply_override, load_config, to_yaml
from .errors import echo

OBJECTIVES = {"success_rate": ("test_success_rate", "best_test_success_rate"),
              "fitness": ("test_fitness", "best_test_fitness")}
SAMPLERS = ("tpe", "random")
TUNE = "tune.yaml"
BEST = "best.yaml"
RESUME = "resume_run"  # a re-queued trial's user attribute: the folder to resume


def optuna_module():
    try:
        import optuna
    except ImportError:
        raise ConfigError("mrpm tune needs Optuna: pip install 'mrpm[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


# ------------------------------------------------------------------------- the search space

@dataclass(frozen=True)
class Dimension:
    """One option of the search space: ``choices``, or a range ``low``..``high``
    (integers when both are integers; ``log`` for a log-uniform float)."""

    key: str
    choices: tuple | None = None
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False

    def suggest(self, trial) -> Any:
        if self.choices is not None:
            return trial.suggest_categorical(self.key, list(self.choices))
        if isinstance(self.low, int) and isinstance(self.high, int):
            return trial.suggest_int(self.key, self.low, self.high, log=self.log)
        return trial.suggest_float(self.key, float(self.low), float(self.high), log=self.log)


def load_space(path: Path, base: Config) -> list[Dimension]:
    """A search space file: a YAML mapping from ``section.key`` to a list of choices or to
    ``{low: L, high: H[, log: true]}``. Every key must be an option and every value one it
    takes (ConfigError, one line)."""
    from .paths import check_path

    path = check_path(path, "--space")
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"search space file not found: {echo(path)}") from None
    except (OSError, yaml.YAMLError, ValueError, RecursionError):
        raise ConfigError(f"--space {echo(path)} is not readable YAML") from None
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"--space {echo(path)} names no option: write a mapping such as "
                          f"'maddpg.lr_actor: {{low: 1e-4, high: 1e-2, log: true}}'")
    space = []
    for key, spec in data.items():
        where = f"--space {echo(path)}: {echo(key)}"
        if isinstance(spec, list) and spec and all(isinstance(v, (bool, int, float, str))
                                                   for v in spec):
            dim = Dimension(str(key), choices=tuple(spec))
            values = list(spec)
        elif isinstance(spec, dict) and {"low", "high"} <= set(spec) <= {"low", "high", "log"}:
            low, high, log = spec["low"], spec["high"], spec.get("log", False)
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       for v in (low, high)) or not low < high or not isinstance(log, bool):
                raise ConfigError(f"{where}: low and high must be numbers with low < high")
            if log and low <= 0:
                raise ConfigError(f"{where}: a log range needs low > 0")
            dim, values = Dimension(str(key), low=low, high=high, log=log), [low, high]
        else:
            raise ConfigError(f"{where} must be a list of choices or {{low: L, high: H}}")
        for value in values:
            try:
                apply_override(base, f"{key}={_text(value)}").validate()
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
        space.append(dim)
    return space


def overrides(params: dict) -> list[str]:
    """A trial's settings as ``section.key=value`` overrides."""
    return [f"{k}={_text(v)}" for k, v in params.items()]


def _text(value) -> str:
    """A value as an override writes it (YAML: 0.001, true, mlp)."""
    return yaml.safe_dump(value).strip().removesuffix("...").strip()


# ------------------------------------------------------------------------- pruning

class Pruner:
    """A training run's watcher (``runs.training.train(watch=...)``): reports each new test
    value to the Optuna trial and asks the run to stop when the pruner says so."""

    def __init__(self, trial, column: str):
        self.trial, self.column = trial, column
        self.reported: set[int] = set()
        self.stop = False

    def start(self, columns) -> None:
        self.write(columns)  # a resumed trial reports what it had trained

    def write(self, columns) -> None:
        for g, value in zip(columns.get("generation", []), columns.get(self.column, [])):
            g, value = int(g) + 1, float(value)  # step: generations trained
            if math.isnan(value) or g in self.reported:
                continue
            self.trial.report(value, g)
            self.reported.add(g)
            if self.trial.should_prune():
                self.stop = True
                return

    def close(self) -> None:
        pass


# ------------------------------------------------------------------------- the study

@dataclass(frozen=True)
class TuneSpec:
    """What ``mrpm tune`` was asked (tune.yaml)."""

    case: str | None
    method: str | None
    preset: str | None
    sets: tuple[str, ...]
    space: str
    trials: int
    objective: str
    sampler: str
    seed: int
    startup: int
    storage: str
    study: str

    def config(self, params: dict | None = None) -> Config:
        sets = list(self.sets) + ([f"train.method={self.method}"] if self.method else [])
        return load_config(self.preset, self.case, sets + overrides(params or {}))


def open_study(spec: TuneSpec, optuna, seed_offset: int = 0):
    """Create the study in its storage, or load it (ConfigError if the storage fails)."""
    sampler = (optuna.samplers.TPESampler(seed=spec.seed + seed_offset,
                                          n_startup_trials=spec.startup)
               if spec.sampler == "tpe" else optuna.samplers.RandomSampler(spec.seed + seed_offset))
    pruner = optuna.pruners.MedianPruner(n_startup_trials=spec.startup, n_warmup_steps=0)
    with storage_errors(spec.storage):
        return optuna.create_study(study_name=spec.study, storage=spec.storage,
                                   sampler=sampler, pruner=pruner, direction="maximize",
                                   load_if_exists=True)


class storage_errors:
    """``with storage_errors(url):`` a failure of the study's storage (which Optuna and
    SQLAlchemy manage) becomes one line; the trials' run folders are not touched by it."""

    def __init__(self, url: str):
        self.url = url

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if exc is None or not isinstance(exc, Exception) or isinstance(exc, ConfigError):
            return False
        module = type(exc).__module__
        if module.startswith(("sqlalchemy", "optuna", "sqlite3", "alembic")) or isinstance(
                exc, (OSError, ValueError, KeyError)):
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConfigError(f"the study's storage {echo(self.url)} failed: {echo(first)} "
                              f"(the trials' run folders keep what they trained)") from None
        return False


def requeue_stale(study, optuna) -> int:
    """Trials a killed study left RUNNING: marked failed and queued again with their
    settings and their run folder to resume. Returns how many."""
    stale = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    for t in stale:
        study._storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)
        study.enqueue_trial(t.params, user_attrs={RESUME: t.user_attrs.get("run", "")})
    return len(stale)


def finished(study, optuna) -> int:
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=done))


def run_trial(trial, spec: TuneSpec, tune_dir: Path, device, optuna) -> float:
    """Train one trial into its run folder (resuming a re-queued one) and return its value."""
    from .runs.checkpoint import list_checkpoints
    from .runs.training import new_run, train

    space = load_space(Path(spec.space), spec.config())
    params = {d.key: d.suggest(trial) for d in space}
    cfg = spec.config(params)
    resume = trial.user_attrs.get(RESUME)
    folder = Path(resume) if resume and list_checkpoints(Path(resume)) else (
        tune_dir / "runs" / f"trial-{trial.number:04d}")
    trial.set_user_attr("run", str(folder))
    column, best = OBJECTIVES[spec.objective]
    pruner = Pruner(trial, column)
    if folder.is_dir() and list_checkpoints(folder):
        summary = train(cfg, folder, device, resume=True, quiet=True, watch=pruner)
    else:
        with new_run(cfg, folder):
            summary = train(cfg, folder, device, quiet=True, watch=pruner)
    trial.set_user_attr("generations", summary["generations"])
    if pruner.stop:
        raise optuna.TrialPruned()
    value = summary[best]
    return value if not math.isnan(value) else -math.inf


def optimize(spec: TuneSpec, tune_dir: Path, device, worker: int = 0) -> None:
    """Run trials until the study has ``spec.trials`` finished ones."""
    optuna = optuna_module()
    study = open_study(spec, optuna, worker)
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    with storage_errors(spec.storage):
        study.optimize(lambda t: run_trial(t, spec, tune_dir, device, optuna),
                       callbacks=[optuna.study.MaxTrialsCallback(spec.trials, states=done)],
                       catch=(), gc_after_trial=False)


def _worker(spec: TuneSpec, tune_dir: str, device: str, threads: int, worker: int) -> None:
    """A ``--jobs`` worker process: the same study, its own sampler seed."""
    from .device import resolve_device, set_threads
    from .stopping import stop_on_sigterm

    stop_on_sigterm()
    set_threads(threads)
    optimize(spec, Path(tune_dir), resolve_device(device), worker)


def run_study(spec: TuneSpec, tune_dir: Path, device: str, jobs: int, threads: int) -> dict:
    """Resume or start the study, run it to ``spec.trials`` finished trials on ``jobs``
    processes, and write the trials' table and the best preset."""
    optuna = optuna_module()
    study = open_study(spec, optuna)
    with storage_errors(spec.storage):
        requeued = requeue_stale(study, optuna)
        todo = spec.trials - finished(study, optuna)
    if todo > 0:
        if jobs == 1:
            from .device import resolve_device

            optimize(spec, tune_dir, resolve_device(device))
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
                futures = [pool.submit(_worker, spec, str(tune_dir), device, threads, w)
                           for w in range(min(jobs, todo))]
                for f in futures:
                    f.result()
    with storage_errors(spec.storage):
        trials = study.get_trials(deepcopy=False)
    return write_results(spec, tune_dir, trials, optuna, requeued)


# ------------------------------------------------------------------------- results

def trial_rows(trials, keys: list[str]) -> list[dict]:
    rows = []
    for t in trials:
        rows.append({"trial": t.number, "state": t.state.name.lower(),
                     "value": t.value if t.value is not None else math.nan,
                     "last_report": (t.intermediate_values[max(t.intermediate_values)]
                                     if t.intermediate_values else math.nan),
                     "generations": t.user_attrs.get("generations", ""),
                     **{k: t.params.get(k, "") for k in keys},
                     "run": t.user_attrs.get("run", "")})
    return rows


def write_results(spec: TuneSpec, tune_dir: Path, trials, optuna, requeued: int = 0) -> dict:
    from .runs.folder import json_text, shown_path, write_text_atomic

    keys = list(dict.fromkeys(k for t in trials for k in t.params))
    rows = trial_rows(trials, keys)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=["trial", "state", "value", "last_report",
                                             "generations", *keys, "run"], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(tune_dir / "trials.csv", buf.getvalue())
    head = "| " + " | ".join(["trial", "state", f"{spec.objective}", "last report",
                             "generations", *keys, "run"]) + " |\n"
    head += "|---" * (6 + len(keys)) + "|\n"
    body = "".join("| " + " | ".join(_cell(r[c]) for c in ["trial", "state", "value",
                                                          "last_report", "generations",
                                                          *keys, "run"]) + " |\n"
                   for r in rows)
    write_text_atomic(tune_dir / "trials.md", head + body)
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    summary = {"tune": shown_path(tune_dir), "storage": spec.storage, "study": spec.study,
               "objective": spec.objective, "trials": len(trials),
               "complete": len(complete),
               "pruned": sum(t.state == optuna.trial.TrialState.PRUNED for t in trials),
               "failed": sum(t.state == optuna.trial.TrialState.FAIL for t in trials),
               "requeued": requeued, "table_md": shown_path(tune_dir / "trials.md"),
               "table_csv": shown_path(tune_dir / "trials.csv")}
    if complete:
        best = max(complete, key=lambda t: t.value)
        cfg = spec.config(best.params)
        header = (f"# mrpm tune: the best of {len(trials)} trials ({spec.study}), trial "
                  f"{best.number}, {spec.objective} {best.value:.6g} on its test episodes\n"
                  + "".join(f"# {o}\n" for o in overrides(best.params)))
        write_text_atomic(tune_dir / BEST, header + to_yaml(cfg))
        summary.update(best_trial=best.number, best_value=best.value,
                       best_params=best.params, best_preset=shown_path(tune_dir / BEST))
    summary["rows"] = rows
    return json.loads(json_text(summary))


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)

