"""One job of a sweep: train a learner (or take a scripted defender) and evaluate it.

A job is plain data, so that a process pool or a Ray cluster can ship it. It writes into
``SWEEP/runs/<job name>/``; ``result.json`` there marks it finished, so a sweep that is run
again reuses finished jobs, resumes half-trained runs from their last checkpoint, and
redoes the rest.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from ..config import BUDGET, Config, ConfigError, extends, load_config
from ..device import batch_workers
from ..evaluation import evaluate_into, scripted_policy
from ..names import SCRIPTED
from .grid import grid_suffix
from ..runs.folder import claim_folder, json_text, shown_path, write_records, write_text_atomic
from ..runs.lock import hold

RESULT = "result.json"


@dataclass(frozen=True)
class Job:
    """Train ``method`` (or evaluate the scripted defender ``method``) on ``case``."""

    case: str
    method: str
    variant: str
    seed: int
    episodes: int
    eval_seed: int = 0
    preset: str | None = None
    overrides: tuple[str, ...] = field(default=())
    grid: tuple[str, ...] = field(default=())  # the grid point's overrides (grid.py)
    logger: str = "none"  # runs/loggers.py; how a run is watched, not what it is

    @property
    def scripted(self) -> bool:
        return self.method in SCRIPTED

    @property
    def name(self) -> str:
        if self.scripted:
            return f"{self.case}-{self.method}{grid_suffix(self.grid)}"
        return f"{self.case}-{self.method}-{self.variant}-s{self.seed}{grid_suffix(self.grid)}"

    def config(self) -> Config:
        """The job's resolved config (raises ConfigError on bad input)."""
        sets = list(self.overrides) + list(self.grid)
        if not self.scripted:
            sets += [f"train.method={self.method}", f"reward.variant={self.variant}",
                     f"train.seed={self.seed}"]
        return load_config(self.preset, self.case, sets)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["overrides"], d["grid"] = list(self.overrides), list(self.grid)
        return d


# How a job's config was spelled (a preset file, --set overrides) and how it is watched
# (--logger) are not part of what it is: two jobs are the same when the other fields and
# their resolved configs agree.
SPELLING = ("preset", "overrides", "logger")


def same_job(stored: dict, job: Job) -> bool:
    """Whether a stored job's identity (case, method, variant, seeds, episodes, grid
    point) is ``job``'s. Results stored before grids existed have no grid: the empty one."""
    def identity(d: dict) -> dict:
        return {"grid": [], **{k: v for k, v in d.items() if k not in SPELLING}}
    return identity(stored) == identity(job.to_dict())


def job_folder(sweep_dir: Path, job: Job) -> Path:
    return sweep_dir / "runs" / job.name


# The config sections a method does not read: a finished job is reused when every other
# section is as the job's config has it (a scripted defender's evaluation stays valid
# when only the learners' settings changed, an MRPM run when only PPO's did).
UNUSED_SECTIONS = {"scripted": ("net", "maddpg", "de", "ppo", "dagger", "train"),
                   "mappo": ("maddpg", "de", "dagger"), "ippo": ("maddpg", "de", "dagger"),
                   "dagger": ("maddpg", "de", "ppo")}


def read_grid(method: str, point: tuple[str, ...]) -> tuple[str, ...]:
    """The part of a grid point that ``method`` reads (a scripted defender's evaluation
    does not change with the learners' settings, so it is not repeated per grid point)."""
    key = "scripted" if method in SCRIPTED else method
    unused = UNUSED_SECTIONS.get(key, ("ppo",))
    return tuple(a for a in point if a.split(".", 1)[0] not in unused)


def same_settings(method: str, a: Config, b: Config) -> bool:
    """Whether two configs agree on every section ``method`` reads."""
    key = "scripted" if method in SCRIPTED else method
    unused = UNUSED_SECTIONS.get(key, ("ppo", "dagger"))
    da, db = a.to_dict(), b.to_dict()
    return all(da[k] == db[k] for k in da if k not in unused)


def _holds_config(folder: Path, job: "Job", cfg: Config) -> bool:
    """Whether the run folder's resolved ``config.yaml`` has ``cfg``'s settings for the
    job's method."""
    from ..runs.training import load_run_config

    return same_settings(job.method, load_run_config(folder), cfg)


def _continues(folder: Path, job: "Job", cfg: Config) -> bool:
    """Whether the run in ``folder`` is the job's with a smaller budget: the job's config
    only raises train.generations, max_env_steps or max_minutes (``config.extends``), so
    the run goes on to the new budget by resuming."""
    from ..runs.training import load_run_config

    stored = load_run_config(folder)
    grown = replace(stored, train=replace(stored.train, **{k: getattr(cfg.train, k) for k in BUDGET}))
    return extends(stored, grown) and same_settings(job.method, grown, cfg)


def located(result: dict, shown: str) -> dict:
    """``result`` with its run folder (and that folder's files) named ``shown``: where the
    run is now, however the folder was named when it ran (moved sweeps, Ray workers)."""
    result = {**result, "run": shown}
    if "train" in result:
        result["train"] = {**result["train"], "run": shown}
    if "eval" in result:
        result["eval"] = {**result["eval"], "eval_file": str(Path(shown) / "eval.h5")}
    return result


def finished_result(sweep_dir: Path, job: Job) -> dict | None:
    """The stored result of ``job`` if it already ran to the end with these settings: the
    same job and the same resolved config in every section its method reads (so an edited
    preset is not silently reused, while the same settings reached through other --set
    overrides are), with its paths naming the folder where it is now."""
    folder = job_folder(sweep_dir, job)
    try:
        result = json.loads((folder / RESULT).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(result.get("job"), dict) or not same_job(result["job"], job):
        return None
    try:
        same = _holds_config(folder, job, job.config())
    except ConfigError:
        return None
    return located(result, shown_path(folder)) if same else None


def run_job(job: Job, sweep_dir: Path, device: str = "cpu", threads: int = 1,
            shown_dir: str | None = None, wait: bool = False) -> dict:
    """Run one job to its end (reusing whatever of it is already on disk) and return its
    result, also written to ``result.json`` in the job's folder, holding the folder's lock
    throughout (``FolderBusy`` if another process holds it, unless ``wait``: then after
    it, most often to find its result). Paths in the result name the sweep folder as
    ``shown_dir`` (default: ``shown_path(sweep_dir)``)."""
    with hold(job_folder(sweep_dir, job), wait=wait):
        return _run_job(job, sweep_dir, device, threads, shown_dir)


def _run_job(job: Job, sweep_dir: Path, device: str, threads: int,
             shown_dir: str | None) -> dict:
    from ..device import resolve_device, set_threads
    from ..runs.training import best_team_policy, new_run, train

    folder = job_folder(sweep_dir, job)
    shown = str(Path(shown_dir) / "runs" / job.name) if shown_dir else shown_path(folder)
    done = finished_result(sweep_dir, job)
    if done is not None:
        return located(done, shown)
    set_threads(threads)
    dev = resolve_device(device)
    cfg = job.config()
    t0 = time.perf_counter()
    result: dict = {"job": job.to_dict(), "name": job.name, "run": shown}
    if job.scripted:
        scripted_policy(job.method, cfg)  # refused before the folder is claimed
        with claim_folder(folder, "evaluate-baseline") as folder:
            result["eval"] = evaluate_into(folder, cfg, lambda env: scripted_policy(job.method, cfg),
                                           job.name, job.episodes, job.eval_seed, dev,
                                           quiet=True, workers=batch_workers(dev))
            write_records(folder, cfg, kind="evaluate-baseline")
    else:
        if (folder / "config.yaml").is_file():
            if not (_holds_config(folder, job, cfg) or _continues(folder, job, cfg)):
                raise ConfigError(f"{folder} holds a run with other settings; remove it or "
                                  f"choose another --out")
            result["train"] = train(cfg, folder, dev, resume=True, quiet=True,
                                    logger=job.logger)
        else:
            with new_run(cfg, folder):
                result["train"] = train(cfg, folder, dev, quiet=True, logger=job.logger)
        _, policy = best_team_policy(folder, dev)
        result["eval"] = evaluate_into(folder, cfg, lambda env: policy, job.name,
                                       job.episodes, job.eval_seed, dev, quiet=True,
                                       workers=batch_workers(dev))
    result["seconds"] = round(time.perf_counter() - t0, 3)
    result = located(result, shown)
    write_text_atomic(folder / RESULT, json_text(result, indent=1), "the job's result")
    return result
