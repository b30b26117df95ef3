"""`mrpm train`: run folders, resume, determinism, bad checkpoints."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mrpm_cli.cli.app import main
from mrpm_cli.learners.methods import LEARNERS
from mrpm_cli.learners.trainer import CORE_COLUMNS
from mrpm_cli.runs.h5 import read_table
from train_runs import assert_resume_equals_one_go, assert_same, metrics, train, train_resume

METHODS = ["mrpm", "mrpm-we", "maddpg", "de", "mappo", "ippo"]


@pytest.mark.parametrize("method", METHODS)
def test_every_method_writes_a_run_folder(method, tmp_path, capsys):
    run = tmp_path / method
    code, out, err = train(["--method", method, "--generations", "2", "--out", str(run),
                            "--json"], capsys)
    assert code == 0, err
    for name in ("config.yaml", "command.txt", "meta.yaml", "metrics.h5", "best_team.pt"):
        assert (run / name).is_file(), name
    assert [p.name for p in (run / "checkpoints").iterdir()] == ["gen-000000002.pt"]
    cols = metrics(run)
    assert cols["generation"].tolist() == [0, 1]
    assert np.all(np.diff(cols["env_steps"]) > 0)
    assert np.isfinite(cols["test_success_rate"][1])  # tested at generation 2
    if method == "de":
        assert cols["grad_updates"].tolist() == [0, 0]
    # the loop's columns and the learner's own, each a value of its own (no copies)
    assert set(cols) | {"wall_time"} == set(CORE_COLUMNS) | set(LEARNERS[method].columns)
    assert "method: " + method in (run / "config.yaml").read_text()


def test_json_before_the_first_test_is_strict_json(tmp_path, capsys):
    """One generation of the smoke preset (tests every 2): no test SR yet, printed as null."""
    code, out, err = train(["--method", "de", "--generations", "1", "--out",
                            str(tmp_path / "run"), "--json"], capsys)
    assert code == 0, err
    report = json.loads(out, parse_constant=lambda name: pytest.fail(f"{name} in JSON"))
    assert report["generations"] == 1 and report["best_test_success_rate"] is None


def test_default_run_folder_name(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MRPM_RUNS_DIR", str(tmp_path))
    code, _, err = train(["--method", "de", "--reward", "uc", "--generations", "1",
                          "--seed", "3"], capsys)
    assert code == 0, err
    assert (tmp_path / "2v3-de-uc-s3" / "metrics.h5").is_file()


def test_resume_equals_one_go_and_same_seed_same_run(tmp_path, capsys):
    one, two, again = tmp_path / "one", tmp_path / "two", tmp_path / "again"
    assert train(["--generations", "4", "--out", str(one)], capsys)[0] == 0
    assert train(["--generations", "4", "--out", str(again)], capsys)[0] == 0
    assert_same(metrics(one), metrics(again))
    assert train(["--generations", "3", "--out", str(two)], capsys)[0] == 0  # past a checkpoint
    code, _, err = train_resume(two, 4, capsys)
    assert code == 0, err
    assert_same(metrics(one), metrics(two))


@pytest.mark.slow  # over 25 s on the 2-core machine
def test_resume_after_a_lost_final_checkpoint_drops_and_redoes_rows(tmp_path, capsys):
    one, cut = tmp_path / "one", tmp_path / "cut"
    assert train(["--generations", "5", "--out", str(one)], capsys)[0] == 0
    assert train(["--generations", "5", "--out", str(cut)], capsys)[0] == 0
    (cut / "checkpoints" / "gen-000000005.pt").unlink()  # as if killed after writing metrics
    assert len(metrics(cut)["generation"]) == 5
    code, _, err = train_resume(cut, 5, capsys)
    assert code == 0, err
    assert_same(metrics(one), metrics(cut))


def test_sigkill_then_resume_keeps_every_generation_once(tmp_path):
    run = tmp_path / "killed"
    cmd = [sys.executable, "-m", "mrpm_cli", "train", "--preset", "smoke", "-q",
           "--generations", "40", "--set", "train.checkpoint_every=1", "--out", str(run)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        ckpts = list((run / "checkpoints").glob("gen-*.pt")) if (run / "checkpoints").exists() else []
        if len(ckpts) >= 2:
            break
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    resumed = subprocess.run([sys.executable, "-m", "mrpm_cli", "train", "--resume", str(run),
                              "-q", "--generations", "6"], capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    gens = read_table(run / "metrics.h5")[0]["generation"].tolist()
    assert gens == list(range(6))


def _wait_for(path, proc, seconds=120):
    deadline = time.time() + seconds
    while not path.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    assert path.exists(), f"{path} never appeared"


def test_sigterm_stops_after_its_generation_with_a_checkpoint(tmp_path):
    """SIGTERM: the generation under way ends, a checkpoint is written (none would be
    otherwise: checkpoint_every is far off), exit 143 with one line; the run resumes with
    every generation once."""
    from mrpm_cli.runs.checkpoint import checkpoint_generation, list_checkpoints

    run = tmp_path / "stopped"
    cmd = [sys.executable, "-m", "mrpm_cli", "train", "--preset", "smoke", "-q",
           "--generations", "1000", "--set", "train.checkpoint_every=1000", "--out", str(run)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for(run / "metrics.h5", proc)  # written at generation 2 (the first test)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.startswith("mrpm: stopped (SIGTERM) after generation ") and err.count("\n") == 1
    stopped_at = checkpoint_generation(list_checkpoints(run)[-1])
    assert stopped_at >= 2 and f"generation {stopped_at}," in err
    gens = read_table(run / "metrics.h5")[0]["generation"].tolist()
    assert gens == list(range(stopped_at))
    resumed = subprocess.run([sys.executable, "-m", "mrpm_cli", "train", "--resume", str(run),
                              "-q", "--generations", str(stopped_at + 2)],
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert read_table(run / "metrics.h5")[0]["generation"].tolist() == list(range(stopped_at + 2))


def test_existing_run_folder_is_not_overwritten(tmp_path, capsys):
    run = tmp_path / "run"
    assert train(["--generations", "1", "--out", str(run)], capsys)[0] == 0
    code, _, err = train(["--generations", "1", "--out", str(run)], capsys)
    assert code == 2 and "already holds a run" in err and err.count("\n") == 1


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_corrupt_checkpoint_is_exit_2_with_one_line(damage, tmp_path, capsys):
    run = tmp_path / "run"
    assert train(["--generations", "2", "--out", str(run)], capsys)[0] == 0
    ckpt = run / "checkpoints" / "gen-000000002.pt"
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not a checkpoint")
    code, _, err = train_resume(run, 4, capsys)
    assert code == 2 and "corrupt" in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["train", "--resume", "/nonexistent/run"], "not a run folder"),
    (["train", "--method", "ppo"], "--method"),
    (["train", "--reward", "xyz"], "--reward"),
    (["train", "--resume", "x", "--method", "de"], "--resume takes the run's own config"),
])
def test_bad_train_input(argv, message, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_evaluate_a_trained_run(tmp_path, capsys, monkeypatch):
    import json

    run = tmp_path / "run"
    assert train(["--generations", "2", "--out", str(run)], capsys)[0] == 0
    code = main(["evaluate", str(run), "--episodes", "32", "--json", "-q"])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["episodes"] == 32 and 0 <= report["success_rate"] <= 1
    assert (run / "eval.h5").is_file()
    cols, _ = read_table(run / "eval.h5")
    # evaluation seeds lie in their own space (rng.EVAL_SPACE), never a training seed
    assert all(int(s) >> 32 >= (1 << 30) for s in cols["seed"])
    before = (run / "eval.h5").read_bytes()
    # a changed scene goes to a folder of its own; the run's held-out evaluation stays
    monkeypatch.setenv("MRPM_RUNS_DIR", str(tmp_path / "evals"))
    code = main(["evaluate", str(run), "--episodes", "8", "-q", "--set", "scene.evasion_gain=3",
                 "--set", "scene.intruders=random", "--set", "eval.batch_size=4"])
    assert code == 0, capsys.readouterr().err
    moved = tmp_path / "evals" / "eval-run-2v3-s0-evasion_gain-3-intruders-random"
    assert len(read_table(moved / "eval.h5")[0]["seed"]) == 8
    assert "evasion_gain: 3.0" in (moved / "config.yaml").read_text()
    assert (run / "eval.h5").read_bytes() == before
    assert main(["evaluate", str(run), "--episodes", "8", "-q", "--set", "eval.batch_size=4"]) == 0
    assert len(read_table(run / "eval.h5")[0]["seed"]) == 8  # the same episodes: into the run
    elsewhere = tmp_path / "new" / "folder"  # --out may name a folder that does not exist
    assert main(["evaluate", str(run), "--episodes", "8", "-q", "--out", str(elsewhere)]) == 0
    assert (elsewhere / "eval.h5").is_file() and (elsewhere / "config.yaml").is_file()
    (run / "best_team.pt").write_bytes(b"junk")
    assert main(["evaluate", str(run), "--episodes", "8", "-q"]) == 2
    assert "corrupt" in capsys.readouterr().err


ENTITY = ["--set", "net.encoder=entity", "--set", "net.embed_width=8", "--set", "net.ego_frame=true",
          "--set", "net.polar_inputs=true", "--set", "net.intercept_inputs=true"]


@pytest.mark.slow  # over 25 s on the 2-core machine
def test_entity_run_resumes_as_one_go_and_plays_other_cases(tmp_path, capsys, monkeypatch):
    import json

    from mrpm_cli.runs.h5 import read_table as read

    sets = [ENTITY[i + 1] for i in range(0, len(ENTITY), 2)] + [
        "maddpg.noise_std_min=0.05", "maddpg.twin_critics=true", "maddpg.critic_atoms=11",
        "net.layer_norm=true"]
    assert_resume_equals_one_go(sets, tmp_path, capsys)
    run = tmp_path / "one"
    monkeypatch.setenv("MRPM_RUNS_DIR", str(tmp_path / "evals"))
    for case in ("3v5", "1v1"):
        code = main(["evaluate", str(run), "--case", case, "--episodes", "16", "--json", "-q"])
        out, err = capsys.readouterr()
        assert code == 0, err
        assert json.loads(out)["episodes"] == 16
        cols, _ = read(tmp_path / "evals" / f"eval-one-{case}-s0" / "eval.h5")
        assert len(cols["seed"]) == 16
    assert not (run / "eval.h5").exists()  # the training run's folder is left as it was
    # an MLP run plays only its own case
    mlp = tmp_path / "mlp"
    assert train(["--generations", "1", "--out", str(mlp)], capsys)[0] == 0
    assert main(["evaluate", str(mlp), "--case", "3v5", "--episodes", "8", "-q"]) == 2
    assert "only an entity encoder" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["mrpm", "maddpg"])
def test_a_run_with_metrics_under_the_old_column_names_resumes(method, tmp_path, capsys):
    """A run folder whose metrics.h5 predates the learners' own column names (one DE-shaped
    row for every method, runs/metrics.py) resumes, and its file then holds today's names
    with the values a run played in one go has."""
    from mrpm_cli.runs.h5 import write_atomic_table
    from mrpm_cli.runs.metrics import RENAMED

    one, old = tmp_path / "one", tmp_path / "old"
    assert train(["--method", method, "--generations", "3", "--out", str(one)], capsys)[0] == 0
    assert train(["--method", method, "--generations", "2", "--out", str(old)], capsys)[0] == 0
    cols, attrs = read_table(old / "metrics.h5")
    back = {new: prior for prior, new in RENAMED[method].items() if new is not None}
    written = {back.get(k, k): v for k, v in cols.items()}
    for prior, new in RENAMED[method].items():  # the copies and NaN columns of those runs
        if new is None:
            written[prior] = cols.get("pg_fitness", np.full(2, np.nan))
    assert set(written) != set(cols)
    write_atomic_table(old / "metrics.h5", written, attrs, "the metrics")
    code, _, err = train_resume(old, 3, capsys)
    assert code == 0, err
    assert_same(metrics(one), metrics(old))


def test_a_resume_with_a_larger_budget_goes_on_as_one_go_with_it(tmp_path, capsys):
    """A run that ended at its env-step cap, resumed with --set train.max_env_steps raised,
    has the metrics of one go with the larger cap; a smaller cap or another setting is
    refused in one line."""
    cap = ["--set", "train.generations=100"]
    one, two = tmp_path / "one", tmp_path / "two"
    assert train([*cap, "--set", "train.max_env_steps=2500", "--out", str(one)], capsys)[0] == 0
    assert train([*cap, "--set", "train.max_env_steps=1000", "--out", str(two)], capsys)[0] == 0
    short = len(metrics(two)["generation"])
    code = main(["train", "--resume", str(two), "--set", "train.max_env_steps=2500", "-q"])
    assert code == 0, capsys.readouterr().err
    assert_same(metrics(one), metrics(two))
    assert len(metrics(two)["generation"]) > short
    for bad in ("train.max_env_steps=100", "net.actor_width=8"):
        code = main(["train", "--resume", str(two), "--set", bad, "-q"])
        err = capsys.readouterr().err
        assert code == 2 and "only raise the run's budget" in err and err.count("\n") == 1, err
