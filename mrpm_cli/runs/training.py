"""A training run in its folder: metrics, checkpoints, resume, the best team.

The run folder holds ``config.yaml`` (the resolved config), ``command.txt``, ``meta.yaml``,
``metrics.h5`` (one row per generation), ``checkpoints/gen-*.pt`` and ``best_team.pt``; a
run whose ``ppo.init_from`` is ``preset:NAME`` also holds the run it starts from in
``start/``, trained (or resumed) first, its env steps, updates and minutes counted in the
run's.
``metrics.h5`` and checkpoints are written to temporary names and renamed, metrics first:
a killed run leaves the last complete file of each, and a resume drops the metric rows of
generations after its checkpoint, so no generation is ever recorded twice.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Iterator

import numpy as np
import torch
import yaml

from ..config import START, START_PRESET, Config, ConfigError, start_config, to_yaml
from ..errors import echo
from ..paths import save_torch
from ..learners.trainer import Trainer
from ..progress import bars_enabled, progress_bar, stderr
from ..stopping import Stopped, deferred_stop
from .teams import BEST, check_run_folder, load_run_config  # noqa: F401 (re-exported)
from .teams import best_team_actors, best_team_policy, load_best_team  # noqa: F401
from .checkpoint import (CheckpointError, checkpoint_generation, list_checkpoints,
                         load_checkpoint, save_checkpoint)
from .folder import claim_folder, shown_path, write_records, write_text_atomic
from .h5 import write_atomic_table
from .metrics import read_metrics
from .lock import holds_run_folder
from .loggers import make_logger

METRICS = "metrics.h5"


def default_run_name(cfg: Config) -> str:
    return f"{cfg.scene.case}-{cfg.train.method}-{cfg.reward.variant}-s{cfg.train.seed}"


def trained_generations(run_dir: Path) -> int:
    """Generations a run has trained, by its newest checkpoint (0 without one)."""
    checkpoints = list_checkpoints(run_dir)
    return checkpoint_generation(checkpoints[-1]) if checkpoints else 0


class MetricsLog:
    """Per-generation rows held in memory and written whole to metrics.h5, then handed to
    each of ``views`` (loggers of ``loggers.py``, a tuning trial's pruner: they read the
    rows, they never hold the record)."""

    def __init__(self, path: Path, attrs: dict, views=()):
        self.path, self.attrs = path, attrs
        self.views = tuple(views)
        self.columns: dict[str, list] = {}

    def load(self, generations: int) -> None:
        """Keep the rows of generations 0..generations-1 from an existing file."""
        if not self.path.is_file():
            if generations:
                raise CheckpointError(f"{self.path} is missing but the checkpoint is at "
                                      f"generation {generations}")
            return
        try:
            cols, _ = read_metrics(self.path)  # a run from before the renames: today's names
        except OSError:
            raise CheckpointError(f"{self.path} is corrupt or unreadable") from None
        keep = cols["generation"] < generations if "generation" in cols else slice(0, 0)
        self.columns = {k: list(v[keep]) for k, v in cols.items()}
        if len(self.columns.get("generation", [])) != generations:
            raise CheckpointError(f"{self.path} lacks rows before generation {generations}")
        for view in self.views:
            view.start(self.columns)

    def append(self, row: dict) -> None:
        rows = len(self.columns.get("generation", []))
        for key, value in row.items():
            if isinstance(value, torch.Tensor):
                value = value.detach().cpu().numpy()
            # a column the learner gained after a resumed run's first rows: NaN in those
            self.columns.setdefault(key, [np.full(np.shape(value), np.nan)] * rows).append(value)

    def write(self) -> None:
        if self.columns:
            write_atomic_table(self.path, {k: np.asarray(v) for k, v in self.columns.items()},
                               self.attrs, "the metrics")
            for view in self.views:
                view.write(self.columns)


def _write_best(run_dir: Path, trainer: Trainer) -> None:
    save_torch(run_dir / BEST, {"team": trainer.best_team().cpu(),
                                "n_def": trainer.stage_cfg.scene.n_def,  # the stage's
                                "generation": trainer.generation,
                                "test_fitness": trainer.best_test_fitness,
                                "test_success_rate": trainer.best_test_success}, "the best team")


@contextmanager
def new_run(cfg: Config, run_dir: Path) -> Iterator[Path]:
    """``with new_run(cfg, d): train(cfg, d, ...)``: claim ``d`` for a new training run
    (refusing a folder that holds a run, or anything else that is not an empty or missing
    folder), write its records, and, if the block fails before the first checkpoint, remove
    what it wrote (a run with a checkpoint stays, to be resumed)."""
    if (Path(run_dir) / METRICS).exists() or list_checkpoints(Path(run_dir)):
        raise ConfigError(f"run folder {echo(run_dir)} already holds a run: resume it with "
                          f"--resume {echo(run_dir)}, or choose another --out")
    def started() -> bool:  # a checkpoint of the run, or of the start it trains first
        return bool(list_checkpoints(run_dir) or list_checkpoints(Path(run_dir) / START))

    with claim_folder(run_dir, "train", keep=started) as d:
        write_records(d, cfg, kind="train")
        yield d


@holds_run_folder  # one writer: a second (train --resume, a sweep, a tuning trial) exits 2
def train(cfg: Config, run_dir: Path, device: torch.device, resume: bool = False,
          quiet: bool = False, logger: str = "none", watch=None) -> dict:
    """Train to ``cfg.train.generations`` (or the env-step or wall-time cap), checkpointing
    on the way;
    with ``resume``, continue from the newest checkpoint in ``run_dir``. ``logger``
    (``loggers.LOGGERS``) mirrors metrics.h5 as it is written; ``watch`` (a tuning trial's
    pruner) reads the rows too, and the run ends, checkpointed, at the first write after
    its ``stop`` turns true."""
    views = (make_logger(logger, run_dir),) + ((watch,) if watch is not None else ())
    try:
        return _train(cfg, run_dir, device, resume, quiet, views, logger)
    finally:
        for view in views:
            view.close()


def _train_start(cfg: Config, run_dir: Path, device: torch.device, quiet: bool,
                 logger: str) -> tuple[Config, dict | None]:
    """With ``ppo.init_from preset:NAME``: the start run in ``run_dir/start`` trained to its
    end (made from the preset, or resumed with its own config.yaml, or found finished), and
    ``cfg`` pointing at it, with the start's result; else ``cfg`` and None."""
    if not cfg.ppo.init_from.startswith(START_PRESET):
        return cfg, None
    folder = Path(run_dir) / START
    try:
        if (folder / "config.yaml").is_file():
            result = train(load_run_config(folder), folder, device, resume=True, quiet=quiet,
                           logger=logger)
        else:
            start_cfg = start_config(cfg)
            with new_run(start_cfg, folder):
                result = train(start_cfg, folder, device, quiet=quiet, logger=logger)
    except Stopped:
        raise Stopped(f"stopped (SIGTERM) while training its start ({START}/), checkpointed: "
                      f"continue with --resume {echo(shown_path(run_dir))}") from None
    return replace(cfg, ppo=replace(cfg.ppo, init_from=str(folder))), result


def _train(cfg: Config, run_dir: Path, device: torch.device, resume: bool, quiet: bool,
           views, logger: str = "none") -> dict:
    run_cfg, start = _train_start(cfg, run_dir, device, quiet, logger)
    trainer = Trainer(run_cfg, device)
    if start is not None:  # the run goes on from its start's totals (a resume loads its own)
        trainer.env_steps, trainer.grad_updates = start["env_steps"], start["grad_updates"]
        trainer.wall_time = start["wall_time"]
    log = MetricsLog(run_dir / METRICS, {"config": yaml.safe_dump(cfg.to_dict()),
                                         "method": cfg.train.method,
                                         "variant": cfg.reward.variant,
                                         "case": cfg.scene.case, "seed": cfg.train.seed}, views)
    if resume:
        checkpoints = list_checkpoints(run_dir)
        if checkpoints:
            state = load_checkpoint(checkpoints[-1], device)
            try:
                trainer.load_state_dict(state["trainer"])
            except (KeyError, RuntimeError, ValueError, TypeError) as exc:
                raise CheckpointError(f"checkpoint {checkpoints[-1]} does not match this "
                                      f"run's config ({type(exc).__name__})") from None
        log.load(trainer.generation)
        if trainer.generation > cfg.train.generations:
            raise ConfigError(f"{echo(run_dir)} has trained {trainer.generation} generations, "
                              f"more than --generations {cfg.train.generations}: a resume "
                              f"continues a run, it cannot shorten it")
        if cfg != load_run_config(run_dir):  # a new target (--generations) only
            write_text_atomic(run_dir / "config.yaml", to_yaml(cfg))

    t = cfg.train
    show_bar = bars_enabled(quiet)

    def done() -> bool:
        return trainer.generation >= t.generations or (
            t.max_env_steps > 0 and trainer.env_steps >= t.max_env_steps) or (
            t.max_minutes > 0 and trainer.wall_time >= 60 * t.max_minutes)

    def checkpoint() -> None:
        log.write()
        save_checkpoint(run_dir, trainer.generation, {"trainer": trainer.state_dict()},
                        t.keep_checkpoints)
        _write_best(run_dir, trainer)

    label = f"{cfg.train.method} {cfg.reward.variant} {cfg.scene.case}"
    with progress_bar(label, t.generations, quiet) as bar, deferred_stop() as stop:
        bar.advance(trainer.generation)
        while not done() and not stop.requested and not any(v.stop for v in views):
            stage = trainer.stage
            row = trainer.step()
            log.append(row)
            g = trainer.generation
            if trainer.stage != stage and not quiet:
                stderr.print(f"generation {g}: curriculum stage {trainer.stage} "
                             f"({trainer.stage_cfg.scene.case}) after {trainer.env_steps} env "
                             f"steps ({trainer.wall_time:.0f} s)", highlight=False)
            bar.advance(1, "" if math.isnan(trainer.best_test_success) else
                        f"x* test F_T {trainer.best_test_fitness:.0f}  "
                        f"SR {trainer.best_test_success:.0%}")
            if g % t.test_every == 0:
                log.write()
                if not show_bar and not quiet:
                    stderr.print(f"generation {g}/{t.generations}  env steps "
                                 f"{trainer.env_steps}  test F_T {row['test_fitness']:.0f}  "
                                 f"test SR {row['test_success_rate']:.2%}  "
                                 f"({trainer.wall_time:.0f} s)", highlight=False)
            if g % t.checkpoint_every == 0:
                checkpoint()
    checkpoint()
    if stop.requested:
        raise Stopped(f"stopped (SIGTERM) after generation {trainer.generation}, checkpointed: "
                      f"continue with --resume {echo(shown_path(run_dir))}")
    return {"run": shown_path(run_dir), "method": cfg.train.method, "variant": cfg.reward.variant,
            "case": cfg.scene.case, "stage": trainer.stage, "generations": trainer.generation,
            "env_steps": trainer.env_steps, "grad_updates": trainer.grad_updates,
            "wall_time": round(trainer.wall_time, 3),
            "best_test_success_rate": trainer.best_test_success,
            "best_test_fitness": trainer.best_test_fitness}
