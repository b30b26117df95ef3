"""`mrpm train`: train defenders with MRPM, MRPM-we, MADDPG, DE, MAPPO or IPPO into a run folder."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace
from enum import Enum
from pathlib import Path
from typing import Annotated, Iterator, Optional

import typer
import yaml

from ..config import ConfigError, apply_override, extends
from ..errors import WriteError, echo
from ..runs.folder import runs_dir, shown_path
from ..runs.lock import hold
from ..runs.loggers import check_logger
from ..runs.training import (check_run_folder, default_run_name, load_run_config, new_run,
                             trained_generations, train as train_run)
from .options import (Case, Device, Json, Logger, Out, Preset, Quiet, Set, emit_json,
                      load_config, setup_compute)


class Method(str, Enum):
    mrpm = "mrpm"
    mrpm_we = "mrpm-we"
    maddpg = "maddpg"
    de = "de"
    mappo = "mappo"
    ippo = "ippo"
    dagger = "dagger"


class Variant(str, Enum):
    full = "full"
    u = "u"
    ur = "ur"
    uc = "uc"


@contextmanager
def resumable(run_dir: Path) -> Iterator[None]:
    """A failed write says how to go on when the run has a checkpoint to go on from."""
    try:
        yield
    except WriteError as exc:
        if not trained_generations(run_dir):
            raise
        raise WriteError(f"{exc}; the run is intact at generation "
                         f"{trained_generations(run_dir)}: continue it with --resume "
                         f"{echo(shown_path(run_dir))}") from None


def train(
    case: Case = None,
    method: Annotated[Optional[Method], typer.Option("--method", help="Learner: mrpm (DE + MADDPG + elite selection), mrpm-we (without elite selection), maddpg, de, mappo (PPO with centralised critics), ippo (PPO with independent critics), dagger (plan-level actors by DAgger on lookahead's labels; with --set net.action=plan). Default: the preset's train.method.")] = None,
    reward: Annotated[Optional[Variant], typer.Option("--reward", help="Reward variant: full (MRPM), u, ur, uc (MRPM-II). Default: the preset's reward.variant.")] = None,
    preset: Preset = None,
    overrides: Set = None,
    generations: Annotated[Optional[int], typer.Option("--generations", "-g", min=1, help="Generations to train to (default: the preset's train.generations). With --resume: the run's new target, at least the generations it has trained.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", min=0, help="Training seed (default: the preset's train.seed).")] = None,
    out: Out = None,
    device: Device = "cpu",
    threads: Annotated[Optional[int], typer.Option("--threads", min=1, help="torch intra-op threads (default 1: training tensors are small, and two threads slow down badly when anything else runs).")] = None,
    resume: Annotated[Optional[Path], typer.Option("--resume", metavar="DIR", help="Continue the run in DIR from its newest checkpoint. With --generations or --set train.max_minutes=M / train.max_env_steps=N: on to that larger budget.")] = None,
    logger: Logger = "none",
    as_json: Json = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no progress lines; only the summary.")] = False,
) -> None:
    """Train a defender team and write config.yaml, metrics.h5 (one row per generation),
    checkpoints/ and best_team.pt to a run folder (default runs/<case>-<method>-<reward>-s<seed>).
    A killed run continues with --resume DIR."""
    check_logger(logger)
    dev = setup_compute(device, threads or 1)  # small tensors: one thread is fastest
    if resume is not None:
        if any(v is not None for v in (case, method, reward, preset, seed, out)):
            raise ConfigError("--resume takes the run's own config; only --generations, "
                              "--set of its budget, --device, --threads, --json and --quiet "
                              "may be given with it")
        run_dir = check_run_folder(resume, "--resume")
        with hold(run_dir), resumable(run_dir):  # one writer: a second is refused, exit 2
            cfg = load_run_config(run_dir)
            if overrides:  # a larger budget only: the run goes on to it
                grown = cfg
                for assignment in overrides:
                    grown = apply_override(grown, assignment)
                if not extends(cfg, grown.validate()):
                    raise ConfigError("with --resume, --set may only raise the run's budget: "
                                      "train.max_minutes or train.max_env_steps")
                cfg = grown
            if generations is not None and generations != cfg.train.generations:
                done = trained_generations(run_dir)
                if generations < done:
                    raise ConfigError(f"{echo(run_dir)} has trained {done} generations: "
                                      f"--generations {generations} would shorten it (a "
                                      f"resume only continues a run; give {done} or more)")
                # the new target; config.yaml says so once the checkpoint has loaded
                cfg = replace(cfg, train=replace(cfg.train, generations=generations)).validate()
            summary = train_run(cfg, run_dir, dev, resume=True, quiet=quiet,
                                logger=logger)
    else:
        sets = list(overrides or [])
        if method is not None:
            sets.append(f"train.method={method.value}")
        if reward is not None:
            sets.append(f"reward.variant={reward.value}")
        if generations is not None:
            sets.append(f"train.generations={generations}")
        if seed is not None:
            sets.append(f"train.seed={seed}")
        cfg = load_config(preset, case, sets)
        run_dir = out or runs_dir() / default_run_name(cfg)
        with new_run(cfg, run_dir), resumable(run_dir):
            summary = train_run(cfg, run_dir, dev, quiet=quiet, logger=logger)
    if as_json:
        emit_json(summary)
    else:
        typer.echo(yaml.safe_dump(summary, sort_keys=False).rstrip())
