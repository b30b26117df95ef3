"""Where a sweep's jobs run: worker processes on this machine, or the tasks of a Ray cluster.

Both yield ``(job, result)`` as jobs finish, with ``result["error"]`` set for a job that
failed, so one bad run never loses the others. Each job gets its share of the cores as
torch threads: two threads per job on two cores slow every job down several times.

Locally each job runs in a (spawned) process of its own, at most ``workers`` at once. A
worker that dies (SIGKILL, a segfault, the kernel's OOM killer) fails its job only: the
others go on, and the job is started again, from its last checkpoint, up to ``retries``
times; Ray does the same through its own task retries. A job whose folder another copy of
the sweep holds (its lock, ``runs.lock``) is put back and waited for once the others are
done, so two copies of one sweep share its jobs and both end with the whole table.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import traceback
from collections import deque
from multiprocessing.connection import wait
from pathlib import Path
from typing import Callable, Iterator

from ..config import ConfigError
from ..errors import WriteError
from ..runs.folder import shown_path
from ..runs.lock import FolderBusy
from ..stopping import EXIT_CODE, Stopped, stop_on_sigterm
from .jobs import Job, finished_result, run_job

EXECUTORS = ("local", "ray")
Notify = Callable[[str], None]


def _safe_run(job: Job, sweep_dir: str, device: str, threads: int,
              shown_dir: str | None = None, wait: bool = False) -> dict:
    """``run_job`` that returns its failure instead of raising it (picklable), and
    ``{"held": ...}`` when another process holds the job's folder (unless ``wait``)."""
    try:
        return run_job(job, Path(sweep_dir), device, threads, shown_dir, wait)
    except FolderBusy as exc:
        return {"job": job.to_dict(), "name": job.name, "held": str(exc)}
    except Exception as exc:  # a failed run is reported, the sweep goes on
        known = isinstance(exc, (ConfigError, WriteError))  # their message is one line
        return {"job": job.to_dict(), "name": job.name,
                "error": str(exc) if known else f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}


def _worker(conn, args: tuple) -> None:
    """One job in a worker process; its result goes back through ``conn``. SIGTERM stops
    the job (training at the end of its generation, checkpointed): exit 143."""
    stop_on_sigterm()
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a file-size limit: EFBIG, one line
    try:
        conn.send(_safe_run(*args))
    except Stopped:
        sys.exit(EXIT_CODE)
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the sweep says it
        sys.exit(130)


def _receive(connection) -> dict | None:
    """A worker's result if it sent one, else None (it died before it could)."""
    try:
        return connection.recv() if connection.poll() else None
    except (EOFError, OSError):
        return None


def threads_per_job(jobs: int) -> int:
    return max(1, (os.cpu_count() or 1) // jobs)


def how_it_died(exitcode: int | None) -> str:
    """A dead worker's exit, as a message says it: 'killed by SIGKILL', 'exit code 1'."""
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


def run_local(jobs: list[Job], sweep_dir: Path, workers: int, device: str,
              threads: int | None = None, retries: int = 1,
              notify: Notify | None = None) -> Iterator[tuple[Job, dict]]:
    """Run ``jobs``, ``workers`` at once, each in a process of its own (in this process,
    one after the other, when ``workers`` is 1), with ``threads`` torch threads each
    (default: its share of the cores); a job whose worker died is run again up to
    ``retries`` times."""
    threads = threads or threads_per_job(workers)
    notify = notify or (lambda message: None)
    todo = deque((job, False) for job in jobs)  # (job, wait for its folder's holder)
    if workers == 1:
        while todo:
            job, wait_ = todo.popleft()
            result = _safe_run(job, str(sweep_dir), device, threads, None, wait_)
            if "held" in result:
                notify(f"job {job.name}: {result['held']}; waiting for it at the end")
                todo.append((job, True))
            else:
                yield job, result
        return
    context = multiprocessing.get_context("spawn")  # no forked torch thread pools
    running: dict[str, list] = {}  # job name -> [process, connection, job, wait, result]
    deaths: dict[str, int] = {}

    def start(job: Job, wait_: bool) -> None:
        receive, send = context.Pipe(duplex=False)
        process = context.Process(target=_worker, name=f"mrpm-job-{job.name}", args=(
            send, (job, str(sweep_dir), device, threads, None, wait_)))
        process.start()
        send.close()  # the worker's end: it closes when the worker ends, however
        running[job.name] = [process, receive, job, wait_, None]

    try:
        while todo or running:
            while todo and len(running) < workers:  # none queued: a stop starts no other
                start(*todo.popleft())
            ready = set(wait([s[1] for s in running.values() if s[4] is None]
                             + [s[0].sentinel for s in running.values()]))
            for name, slot in list(running.items()):
                process, receive, job, wait_, _ = slot
                if slot[4] is None and (receive in ready or process.sentinel in ready):
                    slot[4] = _receive(receive)
                if process.sentinel not in ready:
                    continue
                process.join()
                receive.close()
                del running[name]
                result = slot[4]
                if result is None:
                    deaths[name] = deaths.get(name, 0) + 1
                    how = how_it_died(process.exitcode)
                    if deaths[name] <= retries:
                        notify(f"job {name}: its worker died ({how}); running it again "
                               f"from its checkpoint ({deaths[name]} of {retries})")
                        todo.appendleft((job, wait_))
                        continue
                    spent = f"also after {retries} retries" if retries else "with --retries 0"
                    result = {"job": job.to_dict(), "name": name,
                              "error": f"its worker died ({how}), {spent}"}
                if "held" in result:
                    notify(f"job {name}: {result['held']}; waiting for it at the end")
                    todo.append((job, True))
                    continue
                yield job, result
    except BaseException:  # SIGTERM, Ctrl-C, or the caller stopped early: start no more jobs
        for process, *_ in running.values():
            process.terminate()  # SIGTERM: a running job stops (training checkpointed)
        for process, *_ in running.values():
            process.join()
        raise


def run_ray(jobs: list[Job], sweep_dir: Path, address: str | None, device: str,
            retries: int = 1) -> Iterator[tuple[Job, dict]]:
    """Send every job to Ray as one task (one CPU each, one torch thread); start a local
    Ray instance when no ``address`` is given. The sweep folder must be on storage that
    every node sees (the cluster's shared file system). A task whose worker dies is run
    again by Ray, up to ``retries`` times; a job another copy of the sweep holds is waited
    for in its task."""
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
                          max_retries=retries)(_safe_run)
        # Workers write to the absolute folder; the results name it as the caller does.
        pending = {task.remote(job, str(sweep_dir.resolve()), device, 1, shown_path(sweep_dir),
                               True): job for job in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as exc:  # its worker died, retries spent
                    result = {"job": job.to_dict(), "name": job.name,
                              "error": f"its Ray task failed ({type(exc).__name__}), "
                                       f"also after {retries} retries"}
                yield job, result
    finally:
        if started:
            ray.shutdown()


def run_jobs(jobs: list[Job], sweep_dir: Path, executor: str, workers: int, device: str,
             address: str | None = None, threads: int | None = None, retries: int = 1,
             notify: Notify | None = None) -> Iterator[tuple[Job, dict]]:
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
        yield from run_ray(todo, sweep_dir, address, device, retries)
    else:
        yield from run_local(todo, sweep_dir, workers, device, threads, retries, notify)
