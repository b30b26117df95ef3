"""The command line as a user or a script drives it."""

import json
import subprocess
import sys

import h5py
import pytest
import torch

from mrpm_cli.cli.app import main


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_evaluate_json_and_eval_file(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code, out, err = run(["evaluate", "--baseline", "greedy", "--case", "2v3", "--episodes", "40",
                          "--set", "eval.batch_size=16", "--out", str(out_dir), "--json", "-q"],
                         capsys)
    assert code == 0, err
    report = json.loads(out)
    for key in ("episodes", "success_rate", "ci_low", "ci_high", "mean_damaged_intruders",
                "mean_surviving_defenders", "mean_completion_time", "mean_team_fitness",
                "mean_team_reward"):
        assert key in report
    assert report["episodes"] == 40
    assert report["ci_low"] <= report["success_rate"] <= report["ci_high"]
    assert report["platform"].startswith(f"torch {torch.__version__}, cpu ")  # what rounds
    for name in ("config.yaml", "command.txt", "meta.yaml", "eval.h5"):
        assert (out_dir / name).is_file()
    with h5py.File(out_dir / "eval.h5") as f:
        assert f.attrs["platform"] == report["platform"]
        assert f["success"].shape == (40,)
        assert f["member_fitness"].shape == (40, 2)
        assert len(set(f["seed"][()].tolist())) == 40
    assert not list(out_dir.glob("*.tmp"))


def test_written_paths_are_relative_to_the_working_directory(tmp_path, capsys, monkeypatch):
    """An absolute path inside the working directory is recorded relative to it (committed
    results name their folders from the repository root); one outside it as given."""
    monkeypatch.chdir(tmp_path)
    argv = ["evaluate", "--baseline", "static", "--case", "1v1", "--episodes", "8",
            "--out", str(tmp_path / "runs" / "a"), "--json", "-q"]
    monkeypatch.setattr(sys, "argv", ["mrpm", *argv])  # command.txt records sys.argv
    code, out, err = run(argv, capsys)
    assert code == 0, err
    assert json.loads(out)["eval_file"] == "runs/a/eval.h5"
    command = (tmp_path / "runs" / "a" / "command.txt").read_text()
    assert "--out runs/a" in command and str(tmp_path) not in command
    from mrpm_cli.runs.folder import shown_command, shown_path

    assert shown_path("/elsewhere/x") == "/elsewhere/x" and shown_path("rel/x") == "rel/x"
    assert shown_command(["train", f"--out={tmp_path}/r", "--set", "a.b=1"]) == \
        "mrpm train --out=r --set a.b=1"


def test_evaluate_is_repeatable(tmp_path, capsys):
    args = ["evaluate", "--baseline", "greedy", "--case", "3v5", "--episodes", "24",
            "--json", "-q", "--seed", "3"]
    _, out1, _ = run(args + ["--out", str(tmp_path / "a")], capsys)
    _, out2, _ = run(args + ["--out", str(tmp_path / "b")], capsys)
    a, b = json.loads(out1), json.loads(out2)
    a.pop("seconds"), b.pop("seconds"), a.pop("eval_file"), b.pop("eval_file")
    assert a == b


def test_validate_intruders_json(capsys):
    code, out, err = run(["validate-intruders", "--case", "2v2", "--episodes", "16", "--json",
                          "-q"], capsys)
    assert code == 0, err
    rows = json.loads(out)
    assert [(r["defenders"], r["intruders"]) for r in rows] == [
        ("static", "proposed"), ("static", "random"), ("drift", "proposed"), ("drift", "random")]
    for r in rows:
        assert set(r) == {"defenders", "intruders", "all_arrived_rate", "mean_arrived",
                          "mean_time_all_arrived"}


@pytest.mark.parametrize("argv, message", [
    (["evaluate", "--baseline", "nope"], "unknown baseline 'nope'"),
    (["evaluate", "--baseline", "static", "--case", "2x3"], "unknown case '2x3'"),
    (["evaluate", "--baseline", "static", "--preset", "missing.yaml"], "preset file not found"),
    (["evaluate", "--baseline", "static", "--set", "scene.def_v_max=-2"], "must be positive"),
    (["evaluate", "--baseline", "static", "--set", "scene.n_def=0"], "at least 1"),
    (["evaluate", "--baseline", "static", "--episodes", "0"], "--episodes"),
    (["evaluate", "--baseline", "static", "--bogus"], "--bogus"),
    (["evaluate", "--baseline", "static", "--device", "tpu"], "device"),
    (["validate-intruders", "--case", "0v3"], "unknown case"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys, tmp_path):
    code, out, err = run(argv + ["--out", str(tmp_path / "x")] if argv[0] == "evaluate" else argv,
                         capsys)
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()  # nothing half-written


def test_bad_preset_file_is_one_line(tmp_path, capsys):
    preset = tmp_path / "bad.yaml"
    preset.write_text("scene:\n  n_def: 2\n  colour: red\n")
    code, _, err = run(["evaluate", "--baseline", "static", "--preset", str(preset)], capsys)
    assert code == 2 and err.count("\n") == 1 and "scene.colour" in err


def test_help_on_every_command(capsys):
    for argv in (["--help"], ["evaluate", "--help"], ["validate-intruders", "--help"]):
        code, out, _ = run(argv, capsys)
        assert code == 0 and "Usage" in out


def test_preset_help_names_every_preset(capsys):
    from mrpm_cli.config import PRESETS_DIR

    code, out, _ = run(["train", "--help"], capsys)
    flat = " ".join(out.split())
    assert code == 0 and all(p.stem in flat for p in PRESETS_DIR.glob("*.yaml"))
    assert "2v3-plan-ppo" in flat


def test_python_dash_m_entry_point():
    proc = subprocess.run([sys.executable, "-m", "mrpm_cli", "--version"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("mrpm ")


def test_wilson_interval_edges():
    from mrpm_cli.evaluation import wilson_interval

    assert wilson_interval(0, 100)[0] == 0.0 and wilson_interval(100, 100)[1] == 1.0
    low, high = wilson_interval(50, 100)
    assert low == pytest.approx(0.4038, abs=1e-4) and high == pytest.approx(0.5962, abs=1e-4)


COMMITTED_RUN = "results/compare-55min/runs/2v3-mrpm-full-s0"


def test_diagnose_failures_of_a_committed_run_beside_a_baseline(capsys, monkeypatch):
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).parent.parent)
    code, out, err = run(["diagnose", "failures", COMMITTED_RUN, "--baseline", "greedy",
                          "--episodes", "16", "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    assert report["case"] == "2v3" and report["episodes"] == 16
    assert list(report["policies"]) == ["greedy", COMMITTED_RUN]
    for t in report["policies"].values():
        assert 0.0 <= t["success"] <= 1.0 and len(t["done_times"]) == 3
        assert sum(t["split"].values()) == 16
    code, _, err = run(["diagnose", "failures", COMMITTED_RUN, "--case", "3v5"], capsys)
    assert code == 2 and "is a 2v3 run, not 3v5" in err


def test_paired_test_by_hand():
    """McNemar exact: 10 episodes won by a alone and 2 by b alone -> P(X <= 2) for X ~
    Bin(12, 1/2) = (1 + 12 + 66) / 4096, two-sided 0.0386; the paired difference 8/100
    with half-width 1.96 sqrt(12 - 64/100) / 100."""
    import math

    import numpy as np

    from mrpm_cli.evaluation import paired_test

    a = np.array([True] * 10 + [False] * 2 + [True] * 50 + [False] * 38)
    b = np.array([False] * 10 + [True] * 2 + [True] * 50 + [False] * 38)
    r = paired_test(a, b)
    assert (r.episodes, r.a_only, r.b_only) == (100, 10, 2)
    assert math.isclose(r.p_value, 2 * 79 / 4096)
    half = 1.959963984540054 * math.sqrt(12 - 64 / 100) / 100
    assert math.isclose(r.difference, 0.08) and math.isclose(r.ci_high - 0.08, half)
    assert paired_test(a, a).p_value == 1.0 and paired_test(a, a).difference == 0.0
    assert math.isclose(paired_test(np.ones(3, bool), np.zeros(3, bool)).p_value, 0.25)


def test_evaluate_paired_against_an_earlier_evaluation(tmp_path, capsys):
    """--paired: McNemar against another evaluation of the same episodes, its counts those
    of the two eval.h5 files; other episodes are refused before anything is played."""
    import numpy as np

    from mrpm_cli.runs.h5 import read_table

    base = ["evaluate", "--case", "2v3", "-n", "40", "-q", "--threads", "1"]
    assert run(base + ["--baseline", "greedy", "--out", str(tmp_path / "g")], capsys)[0] == 0
    code, out, err = run(base + ["--baseline", "assign", "--out", str(tmp_path / "a"),
                                 "--paired", str(tmp_path / "g"), "--json"], capsys)
    assert code == 0, err
    p = json.loads(out)["paired"]
    a = read_table(tmp_path / "a" / "eval.h5")[0]["success"].astype(bool)
    g = read_table(tmp_path / "g" / "eval.h5")[0]["success"].astype(bool)
    assert (p["a_only"], p["b_only"]) == (int((a & ~g).sum()), int((~a & g).sum()))
    assert p["a_only"] > 0 and np.isclose(p["difference"], a.mean() - g.mean())
    code, _, err = run(base[:4] + ["41", "-q", "--baseline", "assign", "--out",
                                   str(tmp_path / "b"), "--paired", str(tmp_path / "g")], capsys)
    assert code == 2 and "other episodes" in err and err.count("\n") == 1
    assert not (tmp_path / "b").exists()
    code, _, err = run(base + ["--baseline", "assign", "--paired", str(tmp_path / "none")], capsys)
    assert code == 2 and "no eval.h5" in err
