"""A sweep: many jobs into one folder, then its table, learning curves and results.

Layout of ``SWEEP/``: ``sweep.yaml`` (what was asked), ``runs/<job>/`` (one run folder per
job, with ``result.json`` once finished), ``table.md``, ``table.csv``, ``curves-<case>.png``
and ``results.json`` (every job's result). Running the same sweep again reuses finished
jobs and resumes the others.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from ..config import ConfigError
from ..progress import progress_bar, stderr
from ..runs.folder import json_text, shown_path, write_text_atomic
from .executors import run_jobs
from .jobs import Job, job_folder
from .tables import csv_text, markdown, row_label, table_rows


def run_sweep(jobs: list[Job], sweep_dir: Path, by: str, spec: dict, executor: str = "local",
              workers: int = 1, device: str = "cpu", address: str | None = None,
              quiet: bool = False, tables: bool = True, threads: int | None = None) -> dict:
    """Run (or reuse) every job, then (with ``tables``) write the table, the figures and
    results.json.
    Returns the summary that ``--json`` prints; ``summary["failed"]`` lists failed jobs."""
    for job in jobs:
        job.config()  # bad input stops the sweep before any work
    check_sweep_folder(sweep_dir)
    write_text_atomic(sweep_dir / "sweep.yaml", yaml.safe_dump(spec, sort_keys=False))
    results, failed = [], []
    with progress_bar(f"sweep {sweep_dir.name}", len(jobs), quiet) as bar:
        for job, result in run_jobs(jobs, sweep_dir, executor, workers, device, address,
                                        threads):
            if "error" in result:
                failed.append(result)
                stderr.print(f"job {job.name} failed: {result['error']}", highlight=False)
            else:
                results.append(result)
                if quiet or not stderr.is_terminal:
                    stderr.print(f"job {job.name}: SR {result['eval']['success_rate']:.2%} "
                                 f"({result['seconds']:.0f} s)", highlight=False)
            bar.advance(1, f"{len(results)} done, {len(failed)} failed")
    order = list(dict.fromkeys(row_label(j.to_dict(), by) for j in jobs))
    rows = table_rows(results, by, order)
    summary = {"sweep": shown_path(sweep_dir), "rows": rows, "jobs": len(jobs),
               "failed": [f["name"] for f in failed]}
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


def check_sweep_folder(sweep_dir: Path) -> None:
    """Create the sweep folder, or accept an existing one only if it is a sweep's."""
    if sweep_dir.exists() and not sweep_dir.is_dir():
        raise ConfigError(f"{sweep_dir} is a file, not a sweep folder")
    if sweep_dir.is_dir() and any(sweep_dir.iterdir()) and not (sweep_dir / "sweep.yaml").is_file():
        raise ConfigError(f"{sweep_dir} is not empty and is not a sweep folder (no sweep.yaml); "
                          f"choose another --out")
    try:
        sweep_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create sweep folder {sweep_dir}: {exc.strerror}") from None


def learning_curves(jobs: list[Job], sweep_dir: Path, by: str) -> list[str]:
    """One figure per case: reward, fitness and test SR of the learned runs."""
    from ..figures import plot_curves

    figures = []
    for case in dict.fromkeys(j.case for j in jobs):
        runs = [job_folder(sweep_dir, j) for j in jobs if j.case == case and not j.scripted
                and (job_folder(sweep_dir, j) / "metrics.h5").is_file()]
        if runs:
            figures.append(shown_path(plot_curves(runs, sweep_dir / f"curves-{case}.png",
                                                  group_by=by)))
    return figures
