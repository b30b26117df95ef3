"""Faults from the machine and from people running things twice (issue 44): one writer per
run folder, a failed write is one line and loses nothing, a sweep outlives a dead worker.

The write failures are real ones from the kernel: ENOSPC from /dev/full (the temporary
file a write goes to is made a link to it) and EFBIG from a file-size limit
(RLIMIT_FSIZE, as ``ulimit -f`` sets it) on a command in a subprocess."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mrpm_cli.cli.app import main
from mrpm_cli.runs.checkpoint import checkpoint_generation, list_checkpoints
from mrpm_cli.runs.h5 import read_table
from mrpm_cli.runs.lock import LOCK

from train_runs import assert_same, metrics, train, train_resume

SMOKE = ["--preset", "smoke", "-q", "--set", "train.checkpoint_every=1"]
SWEEP = ["--preset", "smoke", "--episodes", "24", "-q", "--set", "train.checkpoint_every=1"]
CLI = [sys.executable, "-m", "mrpm_cli"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err, code, expected):
    """Exactly one line on stderr, no traceback, the exit code expected."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == expected and len(lines) == 1 and "Traceback" not in err, (code, err[-3000:])
    return lines[0]


def temporaries(root):
    return sorted(str(p) for p in Path(root).rglob("*.tmp"))


def wait_for(condition, proc, seconds=180):
    deadline = time.time() + seconds
    while not condition() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert condition(), "the subprocess never got there"


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """An undisturbed smoke run of 6 generations, a checkpoint at each."""
    run_dir = tmp_path_factory.mktemp("ref") / "run"
    assert main(["train", *SMOKE, "-g", "6", "--out", str(run_dir)]) == 0
    return run_dir


# ------------------------------------------------------------------ one writer per run

def test_a_second_writer_is_refused_and_the_first_run_is_undisturbed(ref, tmp_path, capsys):
    """While a run trains (frozen by SIGSTOP, so that it surely holds its lock), a second
    `train --resume` exits 2 at once with one line naming the holder and leaves every
    file as it was; readers do not wait for it. Let go, the run ends as an undisturbed
    one; a holder killed with SIGKILL leaves no claim: a resume takes its run over."""
    for ending in ("continued", "killed"):
        run_dir = tmp_path / ending
        proc = subprocess.Popen([*CLI, "train", *SMOKE, "-g", "6", "--out", str(run_dir)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: (run_dir / "best_team.pt").exists(), proc)
        os.kill(proc.pid, signal.SIGSTOP)
        try:
            files = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
            code, _, err = train_resume(run_dir, 6, capsys)
            line = one_line(err, code, 2)
            assert f"run folder {run_dir} is in use" in line and f"(pid {proc.pid} on host " \
                in line and "started 20" in line and "mrpm train --preset smoke -q" in line, line
            code, _, err = run(["plot", str(run_dir), "--out", str(tmp_path / "c.png")], capsys)
            assert code == 0, err  # a reader does not wait for the writer
            assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()} == files
        finally:
            os.kill(proc.pid, signal.SIGKILL if ending == "killed" else signal.SIGCONT)
        _, err = proc.communicate(timeout=300)
        if ending == "continued":
            assert proc.returncode == 0, err
        else:
            assert proc.returncode == -signal.SIGKILL
            code, _, err = train_resume(run_dir, 6, capsys)
            assert code == 0, err
        assert_same(metrics(ref), metrics(run_dir))
        assert not (run_dir / LOCK).exists() and temporaries(run_dir) == []


def test_readers_read_a_run_while_it_trains(tmp_path, capsys):
    """evaluate, plot, replay and diagnose on a run that is training (a checkpoint each
    generation): each one succeeds without waiting, and the metrics a reader sees are
    those of the last complete generations, the first rows of the run's final file."""
    run_dir = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "train", *SMOKE, "-g", "100000", "--out", str(run_dir)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen = []
    try:
        wait_for(lambda: (run_dir / "best_team.pt").exists(), proc)
        for argv in (["evaluate", str(run_dir), "-n", "16", "-q", "--json"],
                     ["plot", str(run_dir), "--out", str(tmp_path / "curves.png")],
                     ["replay", str(run_dir), "--out", str(tmp_path / "replay.png")],
                     ["diagnose", "failures", str(run_dir), "--baseline", "", "-n", "8",
                      "--json"]):
            code, _, err = run(argv, capsys)
            assert code == 0, (argv, err)
            seen.append(read_table(run_dir / "metrics.h5")[0])
        assert proc.poll() is None  # it trained all along
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=300)
    assert proc.returncode == 143
    final = read_table(run_dir / "metrics.h5")[0]
    for cols in seen:
        k = len(cols["generation"])
        assert k >= 1 and cols["generation"].tolist() == list(range(k))
        assert_same(cols, {key: final[key][:k] for key in cols})


# ------------------------------------------------------------ a failed write: one line

@pytest.mark.parametrize("target, what, intact", [("metrics.h5", "the metrics", 2),
                                                  ("gen-", "the checkpoint", 2),
                                                  ("best_team.pt", "the best team", 3)])
def test_a_full_disk_in_training_is_one_line_and_the_run_resumes_exactly(
        target, what, intact, ref, tmp_path, capsys, full_disk):
    """A run from generation 2 to 6, each checkpoint written metrics first, then the
    checkpoint, then the best team: the first write that fails ends it."""
    run_dir = tmp_path / "run"
    assert train([*SMOKE[2:], "-g", "2", "--out", str(run_dir)], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in (run_dir / "checkpoints").iterdir()}
    full_disk(target)
    code, _, err = train_resume(run_dir, 6, capsys)
    line = one_line(err, code, 1)
    assert line.startswith(f"mrpm: error: cannot write {what} {run_dir}/") and \
        f"No space left on device (ENOSPC); the run is intact at generation {intact}: " \
        f"continue it with --resume {run_dir}" in line, line
    assert temporaries(tmp_path) == [] and not (run_dir / LOCK).exists()
    assert checkpoint_generation(list_checkpoints(run_dir)[-1]) == intact
    if intact == 2:
        assert {p.name: p.read_bytes() for p in (run_dir / "checkpoints").iterdir()} == before
    full_disk("nothing")
    code, _, err = train_resume(run_dir, 6, capsys)
    assert code == 0, err
    assert_same(metrics(ref), metrics(run_dir))


def test_a_full_disk_in_an_evaluation_is_one_line_and_leaves_nothing(tmp_path, capsys,
                                                                     full_disk):
    full_disk("eval.h5")
    code, _, err = run(["evaluate", "--baseline", "greedy", "-n", "16", "-q", "--out",
                        str(tmp_path / "ev")], capsys)
    assert one_line(err, code, 1) == (f"mrpm: error: cannot write the evaluation episodes "
                                      f"{tmp_path}/ev/eval.h5: No space left on device (ENOSPC)")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_in_a_sweep_fails_that_job_only_and_it_resumes_exactly(
        tmp_path, capsys, full_disk):
    """A job whose checkpoint cannot be written fails (one line, exit 1), the other job
    and the table are written; run again, the job resumes to an undisturbed run's
    metrics."""
    argv = ["compare", "--methods", "de,greedy", "--seeds", "1", "--json", *SWEEP]
    assert run([*argv, "--out", str(tmp_path / "ref")], capsys)[0] == 0
    out = tmp_path / "sweep"
    full_disk("gen-000000002.pt")
    code, stdout, err = run([*argv, "--out", str(out)], capsys)
    assert one_line(err, code, 1) == (
        f"mrpm: job 2v3-de-full-s0 failed: cannot write the checkpoint {out}/runs/"
        f"2v3-de-full-s0/checkpoints/gen-000000002.pt: No space left on device (ENOSPC)")
    assert json.loads(stdout)["failed"] == ["2v3-de-full-s0"]
    assert [r["row"] for r in json.loads(stdout)["rows"]] == ["greedy"]
    assert temporaries(tmp_path) == []
    full_disk("nothing")
    code, _, err = run([*argv, "--out", str(out)], capsys)
    assert code == 0, err
    job = Path("runs") / "2v3-de-full-s0"
    assert_same(metrics(tmp_path / "ref" / job), metrics(out / job))


def _file_size_limit(limit):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_a_file_size_limit_is_one_line_and_the_run_resumes_exactly(ref, tmp_path, capsys):
    """As under `ulimit -f`: the first checkpoint past the limit fails with EFBIG (not
    SIGXFSZ: that signal is ignored), one line, exit 1, no temporary file; without the
    limit the run resumes to an undisturbed run's metrics. A sweep's worker processes
    inherit the limit: the learned job fails in one line, the scripted one is in the
    table."""
    run_dir = tmp_path / "run"
    assert train([*SMOKE[2:], "-g", "2", "--out", str(run_dir)], capsys)[0] == 0
    size = max(p.stat().st_size for p in (run_dir / "checkpoints").iterdir())
    limited = subprocess.run([*CLI, "train", "--resume", str(run_dir), "-g", "6", "-q"],
                             capture_output=True, text=True, timeout=300,
                             preexec_fn=_file_size_limit(size // 2))
    line = one_line(limited.stderr, limited.returncode, 1)
    assert "cannot write the checkpoint" in line and "File too large (EFBIG)" in line, line
    assert temporaries(tmp_path) == []
    assert checkpoint_generation(list_checkpoints(run_dir)[-1]) == 2
    code, _, err = train_resume(run_dir, 6, capsys)
    assert code == 0, err
    assert_same(metrics(ref), metrics(run_dir))
    out = tmp_path / "sweep"
    limited = subprocess.run([*CLI, "compare", "--methods", "mrpm,greedy", "--seeds", "1",
                              "--jobs", "2", "--json", *SWEEP, "--out", str(out)],
                             capture_output=True, text=True, timeout=300,
                             preexec_fn=_file_size_limit(size // 2))
    line = one_line(limited.stderr, limited.returncode, 1)
    assert line.startswith("mrpm: job 2v3-mrpm-full-s0 failed: cannot write the checkpoint ") \
        and line.endswith("File too large (EFBIG)"), line
    assert [r["row"] for r in json.loads(limited.stdout)["rows"]] == ["greedy"]
    assert temporaries(tmp_path) == []


def test_a_run_folder_moved_away_while_it_trains_is_one_line(tmp_path):
    """The folder is gone under a training run: its next write fails in one line (exit 1)
    instead of making a new folder in its place."""
    run_dir = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "train", *SMOKE, "-g", "100000", "--out", str(run_dir)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: (run_dir / "best_team.pt").exists(), proc)
    run_dir.rename(tmp_path / "moved")
    _, err = proc.communicate(timeout=300)
    line = one_line(err, proc.returncode, 1)
    assert line.startswith("mrpm: error: cannot write ") and \
        f"its folder {run_dir} is gone (removed or moved while in use)" in line, line
    assert not run_dir.exists()


# --------------------------------------------------- a sweep outlives a dead worker

TWO_JOBS = ["compare", "--methods", "mrpm,maddpg", "--seeds", "1", "--jobs", "2",
            "--threads", "1", *SWEEP, "--set", "train.generations=8"]
JOBS = ("2v3-mrpm-full-s0", "2v3-maddpg-full-s0")


def _sweep(out, *extra, quiet=True):
    argv = [a for a in TWO_JOBS if quiet or a != "-q"]
    return subprocess.Popen([*CLI, *argv, "--json", "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def worker_of(out, job, sweep_pid):
    """The pid of the worker that holds ``job``'s folder (its lock file says), or None."""
    try:
        pid = json.loads((out / "runs" / job / LOCK).read_text())["pid"]
    except (OSError, ValueError, KeyError):
        return None
    return pid if pid != sweep_pid else None


def _kill_when_checkpointed(out, job, proc):
    folder = out / "runs" / job
    wait_for(lambda: len(list_checkpoints(folder)) >= 2 and worker_of(out, job, proc.pid),
             proc)
    os.kill(worker_of(out, job, proc.pid), signal.SIGKILL)


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    out = tmp_path_factory.mktemp("undisturbed") / "sweep"
    assert main([*TWO_JOBS, "--out", str(out)]) == 0
    return out


def test_a_killed_worker_fails_its_job_only_and_the_job_is_retried(tmp_path, undisturbed):
    out = tmp_path / "sweep"
    proc = _sweep(out, quiet=False)
    _kill_when_checkpointed(out, JOBS[0], proc)
    stdout, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert (f"job {JOBS[0]}: its worker died (killed by SIGKILL); running it again from its "
            f"checkpoint (1 of 1)\n") in err
    assert json.loads(stdout)["failed"] == []
    assert [r["row"] for r in json.loads(stdout)["rows"]] == ["MRPM", "MADDPG"]
    for job in JOBS:
        assert_same(metrics(undisturbed / "runs" / job), metrics(out / "runs" / job))
    assert temporaries(out) == [] and list(out.rglob(LOCK)) == []


@pytest.mark.slow  # three sweeps of two jobs; the default suite has the retried kill
def test_with_no_retries_a_killed_worker_is_one_line_and_exit_1(tmp_path, undisturbed):
    out = tmp_path / "sweep"
    proc = _sweep(out, "--retries", "0")
    _kill_when_checkpointed(out, JOBS[0], proc)
    stdout, err = proc.communicate(timeout=600)
    assert one_line(err, proc.returncode, 1) == (
        "mrpm: job 2v3-mrpm-full-s0 failed: its worker died (killed by SIGKILL), "
        "with --retries 0")
    assert [r["row"] for r in json.loads(stdout)["rows"]] == ["MADDPG"]
    assert (out / "table.md").is_file()
    again = _sweep(out)  # the same command goes on from the killed job's checkpoint
    stdout, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    for job in JOBS:
        assert_same(metrics(undisturbed / "runs" / job), metrics(out / "runs" / job))
    assert temporaries(out) == []
