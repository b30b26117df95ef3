"""Where a sweep's jobs run: a local process pool, or the tasks of a Ray cluster.

Both yield ``(job, result)`` as jobs finish, with ``result["error"]`` set for a job that
failed, so one bad run never loses the others. Each job gets its share of the cores as
torch threads: two threads per job on two cores slow every job down several times.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Iterator

from ..config import ConfigError
from ..runs.folder import shown_path
from ..stopping import stop_on_sigterm
from .jobs import Job, finished_result, run_job

EXECUTORS = ("local", "ray")


def _safe_run(job: Job, sweep_dir: str, device: str, threads: int,
              shown_dir: str | None = None) -> dict:
    """``run_job`` that returns its failure instead of raising it (picklable)."""
    try:
        return run_job(job, Path(sweep_dir), device, threads, shown_dir)
    except Exception as exc:  # a failed run is reported, the sweep goes on
        return {"job": job.to_dict(), "name": job.name,
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}


def _ignore_sigterm() -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _pool_run(*args) -> dict:
    """A pool worker's job. SIGTERM stops the job under way (training at the end of its
    generation, checkpointed); between jobs a worker ignores it. An idle worker killed by
    SIGTERM would break the pool, and Python 3.11 then waits forever on the others."""
    stop_on_sigterm()
    try:
        return _safe_run(*args)
    finally:
        _ignore_sigterm()


def threads_per_job(jobs: int) -> int:
    return max(1, (os.cpu_count() or 1) // jobs)


def run_local(jobs: list[Job], sweep_dir: Path, workers: int, device: str,
              threads: int | None = None) -> Iterator[tuple[Job, dict]]:
    """Run ``jobs`` in a pool of ``workers`` processes (in this process when 1), each
    with ``threads`` torch threads (default: its share of the cores)."""
    threads = threads or threads_per_job(workers)
    if workers == 1:
        for job in jobs:
            yield job, _safe_run(job, str(sweep_dir), device, threads)
        return
    context = multiprocessing.get_context("spawn")  # no forked torch thread pools
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=_ignore_sigterm)
    waiting, running = iter(jobs), {}

    def start_next() -> None:  # one job per worker, none queued: a stop starts no other
        job = next(waiting, None)
        if job is not None:
            running[pool.submit(_pool_run, job, str(sweep_dir), device, threads)] = job

    try:
        for _ in range(workers):
            start_next()
        while running:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                job = running.pop(future)
                start_next()
                yield job, future.result()
    except BaseException:  # SIGTERM, Ctrl-C, or the caller stopped early: start no more jobs
        for worker in multiprocessing.active_children():
            worker.terminate()  # SIGTERM: a running job stops (training checkpointed), idle ones go on
        pool.shutdown(wait=True)
        raise
    pool.shutdown(wait=True)


def run_ray(jobs: list[Job], sweep_dir: Path, address: str | None, device: str
            ) -> Iterator[tuple[Job, dict]]:
    """Send every job to Ray as one task (one CPU each, one torch thread); start a local
    Ray instance when no ``address`` is given. The sweep folder must be on storage that
    every node sees (the cluster's shared file system)."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray: pip install 'mrpm[ray]'") from None
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise ConfigError(f"cannot reach the Ray cluster at {address}: {exc}") from None
    try:
        task = ray.remote(num_cpus=1, num_gpus=1 if device.startswith("cuda") else 0,
                          max_retries=2)(_safe_run)
        # Workers write to the absolute folder; the results name it as the caller does.
        pending = {task.remote(job, str(sweep_dir.resolve()), device, 1, shown_path(sweep_dir)):
                   job for job in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def run_jobs(jobs: list[Job], sweep_dir: Path, executor: str, workers: int, device: str,
             address: str | None = None, threads: int | None = None
             ) -> Iterator[tuple[Job, dict]]:
    """Finished jobs first (from disk), then the rest on the chosen executor."""
    todo = []
    for job in jobs:
        done = finished_result(sweep_dir, job)
        if done is not None:
            yield job, done
        else:
            todo.append(job)
    if not todo:
        return
    if executor == "ray":
        yield from run_ray(todo, sweep_dir, address, device)
    else:
        yield from run_local(todo, sweep_dir, workers, device, threads)
