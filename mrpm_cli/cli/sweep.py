"""`mrpm compare` (MRPM-I: methods) and `mrpm ablate` (MRPM-II: reward variants): many
runs into one sweep folder, then a table and learning curves."""

from __future__ import annotations

from dataclasses import replace
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import ConfigError, load_config, with_eval
from ..errors import echo, one_line
from ..experiments.executors import EXECUTORS
from ..experiments.grid import parse_grid
from ..experiments.jobs import Job, read_grid
from ..experiments.sweep import run_sweep
from ..evaluation import scripted_policy
from ..names import METHODS, SCRIPTED, VARIANTS
from ..paths import check_path
from ..progress import stderr
from ..runs.folder import runs_dir
from ..runs.loggers import check_logger
from .options import Device, Json, Logger, Preset, Quiet, Set, emit_json

Cases = Annotated[Optional[list[str]], typer.Option("--case", metavar="NvM", help="Case to run, e.g. 2v3; give it twice (--case 2v3 --case 3v5) for both. Default: the preset's.")]
Seeds = Annotated[int, typer.Option("--seeds", min=1, help="Training seeds per learned method or variant (seeds FIRST..FIRST+K-1).")]
FirstSeed = Annotated[int, typer.Option("--first-seed", min=0, help="First training seed.")]
Episodes = Annotated[Optional[int], typer.Option("--episodes", "-n", min=1, help="Held-out evaluation episodes per run (default: the preset's eval.episodes, 100000 in the 2v3, 3v5 and paper presets).")]
EvalSeed = Annotated[int, typer.Option("--eval-seed", min=0, help="Evaluation seed (episodes disjoint from training).")]
Jobs = Annotated[int, typer.Option("--jobs", "-j", min=1, help="Local executor: runs at once; each gets cores/jobs torch threads.")]
SweepThreads = Annotated[Optional[int], typer.Option("--threads", min=1, help="Local executor: torch threads per run (default: cores / --jobs).")]
Executor = Annotated[str, typer.Option("--executor", metavar="local|ray", help="local: worker processes on this machine, one per running job; ray: one Ray task per run (pip install 'mrpm[ray]').")]
Address = Annotated[Optional[str], typer.Option("--address", metavar="ADDR", help="Ray cluster address (e.g. auto or HOST:6379); default: start a local Ray instance.")]
Retries = Annotated[int, typer.Option("--retries", min=0, help="Times a job whose worker died (killed, a segfault, out of memory) is run again from its last checkpoint (local executor with --jobs 2 or more, and Ray).")]
Shard = Annotated[Optional[str], typer.Option("--shard", metavar="I/N", help="Run only every N-th job starting at I (0 <= I < N), e.g. one SLURM array task each; no table is written. Run the sweep once more without --shard to gather the table.")]
Grid = Annotated[Optional[list[str]], typer.Option("--grid", metavar="SECTION.KEY=V1,V2", help="Sweep a setting over values (repeatable: the product of all grid options), for every method and seed; each grid point gets its own runs (folder suffix such as -lr_actor=3e-4), table row and curve.")]
SweepOut = Annotated[Optional[Path], typer.Option("--out", metavar="DIR", help="Sweep folder (default: $MRPM_RUNS_DIR or runs/, then a name from the arguments). Run again to reuse finished runs.")]


def _split(text: str, known: tuple[str, ...], what: str) -> list[str]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [s for s in items if s not in known]
    if not items or unknown:
        raise ConfigError(f"unknown {what} {echo(', '.join(repr(u) for u in unknown)) or '(none given)'}"
                          f" (known: {', '.join(known)})")
    return list(dict.fromkeys(items))


def _sweep(kind: str, cases, labels: list[str], make_jobs, seeds: int, first_seed: int,
           preset, overrides, episodes, eval_seed, jobs, executor, address, out, device,
           as_json, quiet, by: str, shard: str | None, threads: int | None, grid, logger,
           retries: int) -> None:
    check_logger(logger)
    if executor not in EXECUTORS:
        raise ConfigError(f"unknown executor {echo(repr(executor))} (known: {', '.join(EXECUTORS)})")
    if address is not None and executor != "ray":
        raise ConfigError("--address applies to --executor ray only")
    overrides = tuple(overrides or ())
    cases = list(dict.fromkeys(cases or [load_config(preset, None, list(overrides)).scene.case]))
    points = parse_grid(grid, preset)
    all_jobs: list[Job] = []
    for case in cases:
        # --episodes and --eval-seed are checked as eval.episodes and eval.seed
        cfg = with_eval(load_config(preset, case, list(overrides)), episodes, eval_seed)
        n = cfg.eval.episodes
        all_jobs += [replace(job, grid=read_grid(job.method, point), logger=logger)
                     for job in make_jobs(case, cfg, n) for point in points]
    all_jobs = list(dict.fromkeys(all_jobs))  # a scripted defender once, whatever the grid
    part = _parse_shard(shard)
    preset_name = Path(preset).stem if preset else "default"
    sweep_dir = check_path(out, "--out") if out is not None else (
        runs_dir() / f"{kind}-{'-'.join(cases)}-{preset_name}")
    spec = {"command": kind, "cases": cases, "rows": labels, "seeds": seeds,
            "first_seed": first_seed, "preset": preset, "overrides": list(overrides),
            "episodes": episodes, "eval_seed": eval_seed, "executor": executor,
            **({"grid": list(grid)} if grid else {})}
    if part is not None:
        all_jobs = all_jobs[part[0]::part[1]]
    summary = run_sweep(all_jobs, sweep_dir, by, spec, executor, jobs, device, address, quiet,
                        tables=part is None, threads=threads, retries=retries)
    if as_json:
        emit_json(summary)
    elif part is None:
        typer.echo((sweep_dir / "table.md").read_text(), err=True)
        stderr.print(f"sweep written to {sweep_dir}", highlight=False)
    for name, error in summary["errors"].items():  # after the table: what is missing from it
        print(f"mrpm: job {name} failed: {one_line(error)}", file=sys.stderr, flush=True)
    if summary["failed"]:
        raise typer.Exit(1)


def _parse_shard(shard: str | None) -> tuple[int, int] | None:
    if shard is None:
        return None
    try:
        i, n = (int(x) for x in shard.split("/"))
    except ValueError:
        i, n = -1, 0
    if not 0 <= i < n:
        raise ConfigError(f"--shard must be I/N with 0 <= I < N, not {echo(repr(shard))}")
    return i, n


def compare(
    cases: Cases = None,
    methods: Annotated[str, typer.Option("--methods", help=f"Comma-separated learners ({', '.join(METHODS)}) and scripted defenders ({', '.join(SCRIPTED)}).")] = "de,maddpg,mrpm-we,mrpm,assign,greedy",
    reward: Annotated[Optional[str], typer.Option("--reward", help=f"One reward variant for every learner ({', '.join(VARIANTS)}); default: the preset's. Several variants are `mrpm ablate --rewards`.")] = None,
    seeds: Seeds = 3,
    first_seed: FirstSeed = 0,
    preset: Preset = None,
    overrides: Set = None,
    episodes: Episodes = None,
    eval_seed: EvalSeed = 0,
    jobs: Jobs = 1,
    grid: Grid = None,
    retries: Retries = 1,
    shard: Shard = None,
    threads: SweepThreads = None,
    executor: Executor = "local",
    address: Address = None,
    out: SweepOut = None,
    device: Device = "cpu",
    logger: Logger = "none",
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """MRPM-I (the paper's Table 4, Figs. 4-5): train every learned method with K seeds,
    evaluate every run and scripted defender on held-out episodes, and write table.md,
    table.csv and curves-<case>.png to the sweep folder."""
    names = _split(methods, METHODS + tuple(SCRIPTED), "method")
    if reward is not None and reward.strip() not in VARIANTS:
        several = " (--reward takes one; mrpm ablate --rewards takes several)" if "," in reward else ""
        raise ConfigError(f"unknown reward variant {echo(repr(reward))} "
                          f"(known: {', '.join(VARIANTS)}){several}")
    reward = reward.strip() if reward is not None else None

    def make_jobs(case, cfg, n):
        variant = reward or cfg.reward.variant
        out_jobs = []
        for m in names:
            if m in SCRIPTED:
                scripted_policy(m, cfg)  # its settings checked before anything is written
                out_jobs.append(Job(case, m, variant, 0, n, eval_seed, preset, tuple(overrides or ())))
            else:
                out_jobs += [Job(case, m, variant, s, n, eval_seed, preset, tuple(overrides or ()))
                             for s in range(first_seed, first_seed + seeds)]
        return out_jobs

    _sweep("compare", cases, names, make_jobs, seeds, first_seed, preset, overrides, episodes,
           eval_seed, jobs, executor, address, out, device, as_json, quiet, by="method", shard=shard,
           threads=threads, grid=grid, logger=logger, retries=retries)


def ablate(
    cases: Cases = None,
    rewards: Annotated[str, typer.Option("--rewards", help=f"Comma-separated reward variants ({', '.join(VARIANTS)}).")] = "u,ur,uc,full",
    method: Annotated[str, typer.Option("--method", help=f"Learner for every variant ({', '.join(METHODS)}).")] = "mrpm",
    seeds: Seeds = 3,
    first_seed: FirstSeed = 0,
    preset: Preset = None,
    overrides: Set = None,
    episodes: Episodes = None,
    eval_seed: EvalSeed = 0,
    jobs: Jobs = 1,
    grid: Grid = None,
    retries: Retries = 1,
    shard: Shard = None,
    threads: SweepThreads = None,
    executor: Executor = "local",
    address: Address = None,
    out: SweepOut = None,
    device: Device = "cpu",
    logger: Logger = "none",
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """MRPM-II (the paper's reward ablation, Figs. 6-7): train MRPM with each reward variant
    and K seeds, evaluate every run on held-out episodes, and write table.md, table.csv and
    curves-<case>.png to the sweep folder."""
    variants = _split(rewards, VARIANTS, "reward variant")
    if method.strip() not in METHODS:
        raise ConfigError(f"unknown method {echo(repr(method))} (known: {', '.join(METHODS)}; "
                          f"--method takes one)")
    method = method.strip()

    def make_jobs(case, cfg, n):
        return [Job(case, method, v, s, n, eval_seed, preset, tuple(overrides or ()))
                for v in variants for s in range(first_seed, first_seed + seeds)]

    _sweep("ablate", cases, variants, make_jobs, seeds, first_seed, preset, overrides,
           episodes, eval_seed, jobs, executor, address, out, device, as_json, quiet,
           by="variant", shard=shard, threads=threads, grid=grid, logger=logger,
           retries=retries)
