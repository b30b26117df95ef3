"""The fault test of issue 44: a sweep of smoke jobs on more workers than cores, with
workers killed by SIGKILL at seeded random moments and a second copy of the sweep started
beside the first. At the end both copies have succeeded, and every run (its metrics, its
evaluation episodes) is exactly that of an undisturbed sweep with the same seeds, with no
temporary file and no lock left behind.

``python -m pytest -m slow tests/test_fault_sweep.py -s`` prints the moments of the kills
and the figures (jobs, kills, retries, jobs the second copy waited for, exact runs)."""

import csv
import fcntl
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mrpm_cli.cli.app import main
from mrpm_cli.runs.h5 import read_table
from mrpm_cli.runs.lock import LOCK

from train_runs import assert_same, metrics

SEED, KILLS = 44, 6
SWEEP = ["compare", "--methods", "mrpm,maddpg,de,greedy", "--seeds", "2", "--threads", "1",
         "--preset", "smoke", "--episodes", "24", "--set", "train.checkpoint_every=1",
         "--set", "train.generations=10"]


def holders(out: Path, parents: set[int]) -> dict[int, str]:
    """Worker pid -> job, for every job folder whose lock a worker of the sweeps holds now
    (a lock file a killed worker left is not held: the kernel let go of it)."""
    found = {}
    for lock in sorted(out.glob(f"runs/*/{LOCK}")):
        try:
            fd = os.open(lock, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            fcntl.flock(fd, fcntl.LOCK_UN)  # nobody holds it
            continue
        except BlockingIOError:
            pid = json.loads(os.pread(fd, 4096, 0) or b"{}").get("pid")
        except ValueError:
            continue
        finally:
            os.close(fd)
        if pid and _parent(pid) in parents:
            found[pid] = lock.parent.name
    return found


def _parent(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_sweep_outlives_killed_workers_and_a_second_copy(tmp_path):
    ref = tmp_path / "undisturbed"
    assert main([*SWEEP, "-q", "--out", str(ref)]) == 0
    out = tmp_path / "sweep"
    workers = (os.cpu_count() or 1) + 1  # more workers than cores
    cmd = [sys.executable, "-m", "mrpm_cli", *SWEEP, "--jobs", str(workers), "--retries",
           str(KILLS), "--out", str(out)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    start = dict(stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    first = subprocess.Popen(cmd, **start)
    t0 = time.time()
    deadline = t0 + 300
    while not list(out.glob(f"runs/*/{LOCK}")) and first.poll() is None \
            and time.time() < deadline:
        time.sleep(0.05)
    second = subprocess.Popen(cmd, **start)  # beside the first, on the same folder
    copies = {first.pid: "first", second.pid: "second"}
    rng = random.Random(SEED)
    log = [f"{time.time() - t0:6.1f} s: second copy started"]
    kills = 0
    for _ in range(KILLS):
        time.sleep(rng.uniform(2.0, 15.0))  # the seeded moment; then the next worker at work
        running = holders(out, set(copies))
        while not running and (first.poll() is None or second.poll() is None):
            time.sleep(0.1)
            running = holders(out, set(copies))
        if not running:
            log.append(f"{time.time() - t0:6.1f} s: both copies ended before this kill")
            break
        pid = rng.choice(sorted(running))
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            log.append(f"{time.time() - t0:6.1f} s: worker {pid} ended before its kill")
            continue
        kills += 1
        log.append(f"{time.time() - t0:6.1f} s: SIGKILL worker {pid} of the "
                   f"{copies[_parent(pid)] if _parent(pid) else 'a'} copy, job {running[pid]}")
    errs = {name: p.communicate(timeout=1200)[1] for name, p in
            (("first", first), ("second", second))}
    log.append(f"{time.time() - t0:6.1f} s: both copies ended")
    retried = sum(e.count("its worker died (killed by SIGKILL); running it again")
                  for e in errs.values())
    waited = sum(e.count("waiting for it at the end") for e in errs.values())
    jobs = sorted(p.name for p in (ref / "runs").iterdir())
    exact = 0
    for job in jobs:
        a, b = ref / "runs" / job, out / "runs" / job
        if (a / "metrics.h5").exists():
            assert_same(metrics(a), metrics(b))
        ea, eb = read_table(a / "eval.h5")[0], read_table(b / "eval.h5")[0]
        assert ea.keys() == eb.keys()
        for key in ea:
            np.testing.assert_array_equal(ea[key], eb[key], err_msg=f"{job} {key}")
        exact += 1
    figures = (f"fault test: {len(jobs)} jobs, {workers} workers per copy on "
               f"{os.cpu_count()} cores, 2 copies, {kills} workers killed (seed {SEED}), "
               f"{retried} jobs retried, {waited} waits for a job the other copy held, "
               f"{exact} of {len(jobs)} runs exactly as undisturbed")
    print("\n".join([*log, figures]))
    (tmp_path / "faults.log").write_text("\n".join([*log, figures, *errs.values()]))
    assert first.returncode == 0 and second.returncode == 0, errs
    assert kills >= 1 and retried == kills
    assert sorted(str(p) for p in out.rglob("*.tmp")) == []
    assert list(out.rglob(LOCK)) == []
    assert _rows(out) == _rows(ref)  # the table, but for the minutes each run took


def _rows(folder: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "train_minutes"}
            for row in csv.DictReader((folder / "table.csv").open())]
