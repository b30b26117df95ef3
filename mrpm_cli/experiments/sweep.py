"""A sweep: many jobs into one folder, then its table, learning curves and results.

Layout of ``SWEEP/``: ``sweep.yaml`` (what was asked), ``runs/<job>/`` (one run folder per
job, with ``result.json`` once finished), ``table.md``, ``table.csv``, ``curves-<case>.png``
and ``results.json`` (every job's result). Running the same sweep again reuses finished
jobs and resumes the others.
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from ..config import ConfigError
from ..errors import echo, one_line
from ..progress import progress_bar, stderr
from ..stopping import Stopped
from ..runs.folder import SWEEP, claim_folder, json_text, shown_path, write_text_atomic
from .executors import run_jobs
from .jobs import Job, job_folder
from .grid import grid_label
from .tables import csv_text, markdown, row_key, table_rows


def run_sweep(jobs: list[Job], sweep_dir: Path, by: str, spec: dict, executor: str = "local",
              workers: int = 1, device: str = "cpu", address: str | None = None,
              quiet: bool = False, tables: bool = True, threads: int | None = None,
              retries: int = 1) -> dict:
    """Run (or reuse) every job (one whose worker died again up to ``retries`` times),
    then (with ``tables``) write the table, the figures and results.json.
    Returns the summary that ``--json`` prints; ``summary["failed"]`` lists failed jobs
    and ``summary["errors"]`` says why each failed."""
    for job in jobs:
        job.config()  # bad input stops the sweep before any work
    # a sweep interrupted once it holds a job's folder stays, to be run again
    # shared by the sweep's shards and copies: each job holds its own folder's lock
    with claim_folder(sweep_dir, "sweep", keep=lambda: _holds_jobs(sweep_dir), lock=False):
        check_sweep_command(sweep_dir, spec["command"])
        write_text_atomic(sweep_dir / SWEEP, yaml.safe_dump(spec, sort_keys=False))
        try:
            return _run(jobs, sweep_dir, by, spec, executor, workers, device, address, quiet,
                        tables, threads, retries)
        except Stopped:
            raise Stopped("stopped (SIGTERM); the running jobs checkpointed: run the same "
                          "command again to go on") from None


def _holds_jobs(sweep_dir: Path) -> bool:
    runs = sweep_dir / "runs"
    return runs.is_dir() and any(runs.iterdir())


def check_sweep_command(sweep_dir: Path, command: str) -> None:
    """ConfigError if ``sweep_dir`` is the sweep of another command (compare, ablate)."""
    try:
        stored = yaml.safe_load((sweep_dir / SWEEP).read_text())
    except FileNotFoundError:
        return
    except Exception:
        raise ConfigError(f"{echo(sweep_dir / SWEEP)} is not readable YAML") from None
    other = stored.get("command") if isinstance(stored, dict) else None
    if other != command:
        raise ConfigError(f"{echo(sweep_dir)} holds a sweep of {echo(repr(other))}, not of "
                          f"{command!r}: choose another --out")


def _run(jobs, sweep_dir, by, spec, executor, workers, device, address, quiet, tables,
         threads, retries) -> dict:
    results, failed = [], []

    def notify(message: str) -> None:  # a retry, a job another copy holds
        if not quiet:
            print(one_line(message), file=sys.stderr, flush=True)

    with progress_bar(f"sweep {sweep_dir.name}", len(jobs), quiet) as bar:
        for job, result in run_jobs(jobs, sweep_dir, executor, workers, device, address,
                                    threads, retries, notify):
            if "error" in result:
                failed.append(result)  # said once, at the end
            else:
                results.append(result)
                if not quiet and not stderr.is_terminal:
                    stderr.print(f"job {job.name}: SR {result['eval']['success_rate']:.2%} "
                                 f"({result['seconds']:.0f} s)", highlight=False)
            bar.advance(1, f"{len(results)} done, {len(failed)} failed")
    order = list(dict.fromkeys(row_key(j.to_dict(), by) for j in jobs))
    rows = table_rows(results, by, order)
    summary = {"sweep": shown_path(sweep_dir), "rows": rows, "jobs": len(jobs),
               "failed": [f["name"] for f in failed],
               "errors": {f["name"]: f["error"] for f in failed}}
    if not tables:
        return summary
    episodes = jobs[0].episodes if jobs else 0
    write_text_atomic(sweep_dir / "table.md", markdown(rows, episodes))
    write_text_atomic(sweep_dir / "table.csv", csv_text(rows))
    figures = learning_curves(jobs, sweep_dir, by)
    results.sort(key=lambda r: r["name"])
    write_text_atomic(sweep_dir / "results.json",
                      json_text({"spec": spec, "results": results, "failed": failed}, indent=1))
    return {**summary, "table_md": shown_path(sweep_dir / "table.md"),
            "table_csv": shown_path(sweep_dir / "table.csv"), "figures": figures}


def learning_curves(jobs: list[Job], sweep_dir: Path, by: str) -> list[str]:
    """One figure per case: reward, fitness and test SR of the learned runs."""
    from ..figures import plot_curves

    figures = []
    for case in dict.fromkeys(j.case for j in jobs):
        learned = [j for j in jobs if j.case == case and not j.scripted
                   and (job_folder(sweep_dir, j) / "metrics.h5").is_file()]
        runs = [job_folder(sweep_dir, j) for j in learned]
        grids = {job_folder(sweep_dir, j): grid_label(j.grid) for j in learned}
        if runs:
            figures.append(shown_path(plot_curves(runs, sweep_dir / f"curves-{case}.png",
                                                  group_by=by, grids=grids)))
    return figures
