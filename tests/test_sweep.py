"""`mrpm compare` and `mrpm ablate` end to end on the smoke preset: tables, figures,
reuse of finished runs, a killed sweep resumed, Ray, and bad input."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mrpm_cli.cli.app import main

FAST = ["--preset", "smoke", "--set", "train.generations=2", "--episodes", "24", "-q"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def compare_sweep(tmp_path_factory):
    """One finished compare sweep: MRPM and DE (one seed each) and greedy on 2v3."""
    out = tmp_path_factory.mktemp("sweeps") / "compare"
    code = main(["compare", "--case", "2v3", "--methods", "mrpm,de,greedy", "--seeds", "1",
                 "--out", str(out), "--json", *FAST])
    assert code == 0
    return out


def test_compare_writes_table_figure_and_results(compare_sweep, capsys):
    rows = list(csv.DictReader((compare_sweep / "table.csv").open()))
    assert [r["row"] for r in rows] == ["MRPM", "DE", "greedy"]
    assert all(r["case"] == "2v3" for r in rows)
    for r in rows:
        assert 0.0 <= float(r["ci_low"]) <= float(r["sr_mean"]) <= float(r["ci_high"]) <= 1.0
    assert int(rows[0]["grad_updates"]) > 0 and int(rows[1]["grad_updates"]) == 0
    md = (compare_sweep / "table.md").read_text()
    assert "| 2v3 | MRPM | 1 |" in md and "| 2v3 | greedy | 1 |" in md
    png = compare_sweep / "curves-2v3.png"
    assert png.read_bytes()[:4] == b"\x89PNG"
    results = json.loads((compare_sweep / "results.json").read_text())
    assert sorted(r["name"] for r in results["results"]) == [
        "2v3-de-full-s0", "2v3-greedy", "2v3-mrpm-full-s0"]
    for name in ("2v3-mrpm-full-s0", "2v3-de-full-s0"):
        folder = compare_sweep / "runs" / name
        for f in ("config.yaml", "metrics.h5", "best_team.pt", "eval.h5", "result.json"):
            assert (folder / f).is_file(), f


def test_rerun_reuses_finished_runs(compare_sweep, capsys):
    metrics = compare_sweep / "runs" / "2v3-mrpm-full-s0" / "metrics.h5"
    before = metrics.stat().st_mtime_ns
    t0 = time.perf_counter()
    code, out, err = run(["compare", "--case", "2v3", "--methods", "mrpm,de,greedy",
                          "--seeds", "1", "--out", str(compare_sweep), "--json", *FAST], capsys)
    assert code == 0, err
    assert time.perf_counter() - t0 < 10  # nothing trained or evaluated again
    assert metrics.stat().st_mtime_ns == before
    summary = json.loads(out)
    assert summary["jobs"] == 3 and summary["failed"] == []
    assert [r["row"] for r in summary["rows"]] == ["MRPM", "DE", "greedy"]


def test_the_same_settings_spelled_otherwise_are_reused(compare_sweep, capsys):
    """A --set that only restates the preset's value names the same job."""
    metrics = compare_sweep / "runs" / "2v3-mrpm-full-s0" / "metrics.h5"
    before = metrics.stat().st_mtime_ns
    code, out, err = run(["compare", "--case", "2v3", "--methods", "mrpm,de,greedy",
                          "--seeds", "1", "--out", str(compare_sweep), "--json", *FAST,
                          "--set", "net.encoder=mlp", "--set", "de.population=4"], capsys)
    assert code == 0, err
    assert metrics.stat().st_mtime_ns == before
    assert json.loads(out)["failed"] == []


def test_a_moved_sweep_names_its_runs_where_they_are(compare_sweep, tmp_path, capsys,
                                                     monkeypatch):
    """Paths in a sweep's results name the folders from the working directory, also for
    runs reused from a sweep folder that was moved (as committed results are)."""
    shutil.copytree(compare_sweep, tmp_path / "moved")
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["compare", "--case", "2v3", "--methods", "mrpm,de,greedy",
                          "--seeds", "1", "--out", str(tmp_path / "moved"), "--json", *FAST],
                         capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["sweep"] == "moved" and summary["table_md"] == "moved/table.md"
    results = json.loads((tmp_path / "moved" / "results.json").read_text())["results"]
    for r in results:
        assert r["run"] == f"moved/runs/{r['name']}"
        assert r["eval"]["eval_file"] == f"moved/runs/{r['name']}/eval.h5"
        assert r.get("train", {"run": r["run"]})["run"] == r["run"]


def test_killed_sweep_resumes(tmp_path):
    """SIGKILL a sweep once its first run has finished; running it again reuses that run
    and completes the rest."""
    out = tmp_path / "ablate"
    args = [sys.executable, "-m", "mrpm_cli", "ablate", "--case", "2v3", "--rewards", "u,uc",
            "--seeds", "1", "--out", str(out), *FAST]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    first = out / "runs" / "2v3-mrpm-u-s0" / "result.json"
    deadline = time.time() + 900  # a guard against a hang, not a timing: slow under load
    while not first.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    killed = proc.poll() is None
    if killed:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.exists()
    stamp = first.stat().st_mtime_ns
    done = subprocess.run(args + ["--json"], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    assert first.stat().st_mtime_ns == stamp
    summary = json.loads(done.stdout)
    assert [r["row"] for r in summary["rows"]] == ["MRPM-u", "MRPM-uc"]
    assert (out / "curves-2v3.png").stat().st_size > 0


def _endless_compare_sweep(out, methods):
    """A smoke compare sweep, two workers, whose training jobs never end by themselves."""
    args = [sys.executable, "-m", "mrpm_cli", "compare", "--preset", "smoke", "--methods",
            methods, "--seeds", "1", "--jobs", "2", "--threads", "1", "-q",
            "--set", "train.generations=100000", "--set", "train.checkpoint_every=100000",
            "--out", str(out)]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def test_sigterm_stops_a_pool_sweep_with_every_running_job_checkpointed(tmp_path):
    """SIGTERM to the sweep alone: it starts no further job, its two workers end their
    generation and checkpoint, and it exits 143 with one line; no job is marked done."""
    from mrpm_cli.runs.checkpoint import list_checkpoints

    out = tmp_path / "sweep"
    proc = _endless_compare_sweep(out, "mrpm,maddpg,de")
    runs = [out / "runs" / f"2v3-{m}-full-s0" for m in ("mrpm", "maddpg")]
    deadline = time.time() + 180
    while not all((r / "metrics.h5").exists() for r in runs) and proc.poll() is None \
            and time.time() < deadline:
        time.sleep(0.1)
    proc.terminate()
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 143, err
    assert err == ("mrpm: stopped (SIGTERM); the running jobs checkpointed: run the same "
                   "command again to go on\n")
    for run in runs:
        assert len(list_checkpoints(run)) == 1 and not (run / "result.json").exists(), run
    assert not (out / "runs" / "2v3-de-full-s0").exists()  # the third job never started


def test_sigterm_stops_a_pool_sweep_while_one_worker_is_idle(tmp_path):
    """One worker has finished its job and waits for none: SIGTERM still ends the sweep
    (an idle worker killed by it used to break the pool and hang the sweep)."""
    from mrpm_cli.runs.checkpoint import list_checkpoints

    out = tmp_path / "sweep"
    proc = _endless_compare_sweep(out, "mrpm,assign")
    run, idle = out / "runs" / "2v3-mrpm-full-s0", out / "runs" / "2v3-assign"
    deadline = time.time() + 180
    while not ((run / "metrics.h5").exists() and (idle / "result.json").exists()) \
            and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1)  # the assign job's worker is back in the pool, idle
    proc.terminate()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert len(list_checkpoints(run)) == 1 and not (run / "result.json").exists()


def test_shards_then_gather(tmp_path, capsys):
    """Two shards (as two SLURM array tasks would) run one job each; the sweep run once
    more without --shard only gathers them into the table."""
    args = ["ablate", "--case", "2v3", "--rewards", "u,uc", "--seeds", "1",
            "--out", str(tmp_path / "s"), *FAST]
    for shard in ("0/2", "1/2"):
        code, _, err = run(args + ["--shard", shard], capsys)
        assert code == 0, err
        assert not (tmp_path / "s" / "table.md").exists()
    assert len(list((tmp_path / "s" / "runs").glob("*/result.json"))) == 2
    assert run(args + ["--shard", "5/6"], capsys)[0] == 0  # a shard with no job left
    t0 = time.perf_counter()
    code, out, err = run(args + ["--json"], capsys)
    assert code == 0, err
    assert time.perf_counter() - t0 < 10
    assert [r["row"] for r in json.loads(out)["rows"]] == ["MRPM-u", "MRPM-uc"]


@pytest.mark.slow  # over 25 s on the 2-core machine
def test_local_pool_and_ray_give_the_same_table(tmp_path, capsys):
    """Two workers of the local pool, then a real local Ray instance, on the same jobs:
    the runs are seeded, so both tables agree exactly."""
    pytest.importorskip("ray")
    tables = []
    for executor in ("local", "ray"):
        out = tmp_path / executor
        code, _, err = run(["ablate", "--case", "2v3", "--rewards", "full,ur", "--seeds", "1",
                            "--out", str(out), "--executor", executor, "--jobs", "2", *FAST],
                           capsys)
        assert code == 0, err
        tables.append([{k: v for k, v in r.items() if k != "train_minutes"}
                       for r in csv.DictReader((out / "table.csv").open())])
    assert tables[0] == tables[1]
    assert [r["row"] for r in tables[0]] == ["MRPM-full", "MRPM-ur"]


def test_a_finished_job_is_reused_when_only_sections_it_does_not_read_changed():
    from mrpm_cli.config import build_config
    from mrpm_cli.experiments.jobs import same_settings

    base = build_config("smoke")
    ppo = build_config("smoke", overrides=["ppo.lr=0.01"])
    maddpg = build_config("smoke", overrides=["maddpg.lr_actor=0.01"])
    scene = build_config("smoke", overrides=["scene.d_col=3"])
    assert same_settings("mrpm", base, ppo) and not same_settings("mrpm", base, maddpg)
    assert same_settings("mappo", base, maddpg) and not same_settings("ippo", base, ppo)
    assert same_settings("assign", base, ppo) and same_settings("greedy", base, maddpg)
    assert not any(same_settings(m, base, scene) for m in ("assign", "mrpm", "mappo"))


def test_mappo_and_ippo_rows_in_compare_and_ablate(tmp_path, capsys):
    code, out, err = run(["compare", "--case", "2v3", "--methods", "mappo,ippo", "--seeds", "1",
                          "--out", str(tmp_path / "c"), "--json", *FAST], capsys)
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "c" / "table.csv").open()))
    assert [r["row"] for r in rows] == ["MAPPO", "IPPO"]
    assert all(int(r["grad_updates"]) > 0 and int(r["env_steps"]) > 0 for r in rows)
    code, out, err = run(["ablate", "--case", "2v3", "--method", "ippo", "--rewards", "u",
                          "--seeds", "1", "--out", str(tmp_path / "a"), *FAST], capsys)
    assert code == 0, err
    assert [r["row"] for r in csv.DictReader((tmp_path / "a" / "table.csv").open())] == ["IPPO-u"]


@pytest.mark.parametrize("argv, message", [
    (["compare", "--methods", "mrpm,bogus"], "unknown method 'bogus'"),
    (["ablate", "--rewards", "u,xx"], "unknown reward variant 'xx'"),
    (["ablate", "--method", "ppo"], "unknown method 'ppo'"),
    (["compare", "--seeds", "0"], "--seeds"),
    (["compare", "--case", "2x3"], "case"),
    (["compare", "--executor", "slurm"], "unknown executor 'slurm'"),
    (["ablate", "--address", "auto"], "--address applies to --executor ray only"),
    (["ablate", "--shard", "2/2"], "--shard must be I/N"),
])
def test_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path):
    code, out, err = run(argv + ["--out", str(tmp_path / "s"), *FAST], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "s").exists()


def test_out_that_is_not_a_sweep_folder(tmp_path, capsys):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    code, _, err = run(["ablate", "--rewards", "u", "--seeds", "1", "--out",
                        str(tmp_path / "mine"), *FAST], capsys)
    assert code == 2 and "not a sweep folder" in err and len(err.strip().splitlines()) == 1


def test_an_edited_preset_is_not_reused(tmp_path, capsys):
    """A finished run whose config no longer matches the preset is not taken as done."""
    preset = tmp_path / "mine.yaml"
    preset.write_text((Path(__file__).parent.parent / "presets" / "smoke.yaml").read_text())
    argv = ["compare", "--case", "2v3", "--methods", "de,greedy", "--seeds", "1", "--out",
            str(tmp_path / "s"), "--json", "--preset", str(preset), *FAST[2:]]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    preset.write_text(preset.read_text().replace("population: 4", "population: 5"))
    code, out, err = run(argv, capsys)
    assert code == 1  # the sweep ran, but that job failed
    assert "2v3-de-full-s0" in err and "other settings" in err


def test_a_larger_budget_goes_on_from_the_finished_runs(tmp_path, capsys):
    """A sweep run again with a larger env-step cap resumes its finished runs to it, as a
    sweep with that cap from the start trains them."""
    base = ["compare", "--case", "2v3", "--methods", "mrpm", "--seeds", "1", "--json",
            "--preset", "smoke", "--set", "train.generations=100", "--episodes", "24", "-q"]
    code, _, err = run([*base, "--set", "train.max_env_steps=1000", "--out", str(tmp_path / "s")], capsys)
    assert code == 0, err
    code, out, err = run([*base, "--set", "train.max_env_steps=2500", "--out", str(tmp_path / "s")], capsys)
    assert code == 0, err
    code, _, err = run([*base, "--set", "train.max_env_steps=2500", "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err
    from train_runs import assert_same, metrics

    run_name = "runs/2v3-mrpm-full-s0"
    assert_same(metrics(tmp_path / "s" / run_name), metrics(tmp_path / "o" / run_name))
