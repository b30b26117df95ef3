"""`mrpm plot` and `mrpm replay`: figures from runs, sweeps and scripted baselines."""

import json
import shutil

import h5py
import pytest

from mrpm_cli.cli.app import main
from mrpm_cli.config import ConfigError
from mrpm_cli.figures import find_runs

PNG, GIF = b"\x89PNG", b"GIF8"


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def starts_with(path, magic):
    data = path.read_bytes()
    return len(data) > 1000 and data.startswith(magic)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", "--preset", "smoke", "--out", str(path), "-q", "--generations", "4"]) == 0
    return path


@pytest.fixture(scope="module")
def sweep(run_dir, tmp_path_factory):
    """A sweep-like folder holding two runs (copies of one: plotting does not care)."""
    root = tmp_path_factory.mktemp("sweep")
    for name in ("2v3-mrpm-full-s0", "2v3-mrpm-full-s1"):
        shutil.copytree(run_dir, root / "runs" / name)
    (root / "notes").mkdir()
    return root


def test_plot_one_run(run_dir, capsys):
    code, out, err = run(["plot", str(run_dir), "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    assert report == {"figure": str(run_dir / "curves.png"), "runs": 1, "groups": {"MRPM": 1}}
    assert starts_with(run_dir / "curves.png", PNG)
    assert not list(run_dir.glob(".*tmp*"))


def test_plot_sweep_folder(sweep, tmp_path, capsys):
    assert find_runs([sweep]) == sorted((sweep / "runs").iterdir())
    out_file = tmp_path / "figs" / "c.png"
    code, out, err = run(["plot", str(sweep), "--out", str(out_file), "--by", "method",
                          "--x", "env_steps", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out) == {"figure": str(out_file), "runs": 2, "groups": {"MRPM": 2}}
    assert starts_with(out_file, PNG)
    code, out, err = run(["plot", str(sweep), "--out", str(out_file)], capsys)
    assert code == 0 and out == "" and "MRPM (2)" in err
    # against all three x axes at once, one curve per run folder
    code, out, err = run(["plot", str(sweep), "--out", str(out_file), "--by", "run",
                          "--x", "generation,env_steps,wall_time", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["groups"] == {f"{sweep.name}/{r.name}": 1 for r in find_runs([sweep])}
    assert starts_with(out_file, PNG)


def test_replay_run_png_and_gif(run_dir, capsys):
    code, out, err = run(["replay", str(run_dir), "--episode", "1", "--gif", "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    assert report["figure"] == str(run_dir / "replay-ep1.png")
    assert report["gif"] == str(run_dir / "replay-ep1.gif")
    assert starts_with(run_dir / "replay-ep1.png", PNG)
    assert starts_with(run_dir / "replay-ep1.gif", GIF)
    assert report["intercepted"] + report["arrived"] <= 3
    assert isinstance(report["success"], bool) and report["completion_time"] > 0


def test_replay_baseline_is_evaluate_episode(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MRPM_RUNS_DIR", str(tmp_path / "runs"))
    code, out, err = run(["replay", "--baseline", "greedy", "--case", "2v3", "--episode", "1",
                          "--gif", "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    png = tmp_path / "runs" / "replay-greedy-2v3-ep1.png"
    assert report["figure"] == str(png) and report["gif"] == str(png.with_suffix(".gif"))
    assert starts_with(png, PNG) and starts_with(png.with_suffix(".gif"), GIF)
    code, _, err = run(["evaluate", "--baseline", "greedy", "--case", "2v3", "--episodes", "2",
                        "--out", str(tmp_path / "eval"), "--json", "-q"], capsys)
    assert code == 0, err
    with h5py.File(tmp_path / "eval" / "eval.h5") as f:
        assert bool(f["success"][1]) == report["success"]
        assert int(f["damaged_intruders"][1]) == report["intercepted"]
        assert int(f["arrived_intruders"][1]) == report["arrived"]
        assert float(f["completion_time"][1]) == pytest.approx(report["completion_time"], abs=1e-3)


@pytest.mark.slow  # over 25 s on the 2-core machine
def test_replay_several_teams_share_one_episode(run_dir, tmp_path, monkeypatch, capsys):
    """Runs and baselines in one figure: each panel is the episode that team plays alone."""
    monkeypatch.setenv("MRPM_RUNS_DIR", str(tmp_path / "runs"))
    code, out, err = run(["replay", str(run_dir), "--baseline", "greedy,assign", "--episode",
                          "2", "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    png = tmp_path / "runs" / "replay-2v3-ep2.png"
    assert report["figure"] == str(png) and report["gif"] is None and starts_with(png, PNG)
    assert [p["name"] for p in report["panels"]] == ["run", "greedy", "assign"]
    alone = []
    for argv in ([str(run_dir)], ["--baseline", "greedy", "--case", "2v3"],
                 ["--baseline", "assign", "--case", "2v3"]):
        code, out, err = run(["replay", *argv, "--episode", "2", "--json",
                              "--out", str(tmp_path / "one.png")], capsys)
        assert code == 0, err
        alone.append(json.loads(out)["panels"][0])
    assert report["panels"] == alone
    code, out, err = run(["replay", str(run_dir), "--baseline", "greedy", "--episode", "2"],
                         capsys)
    lines = err.splitlines()
    assert code == 0 and out == "" and len(lines) == 3
    assert lines[0].startswith("run: ") and lines[1].startswith("greedy: ")
    assert lines[2] == f"figure written to {png}"


def test_replay_runs_must_share_a_scene(run_dir, tmp_path, capsys):
    other = tmp_path / "other"
    shutil.copytree(run_dir, other)
    text = (other / "config.yaml").read_text()
    assert "d_col: 2.0" in text
    (other / "config.yaml").write_text(text.replace("d_col: 2.0", "d_col: 3.0"))
    code, _, err = run(["replay", str(run_dir), str(other), "--out", str(tmp_path / "x.png")],
                       capsys)
    assert code == 2 and "must share one scene" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()


def test_find_runs_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        find_runs([tmp_path / "missing"])
    with pytest.raises(ConfigError, match="holds no training run"):
        find_runs([tmp_path])


@pytest.mark.parametrize("argv, message", [
    (["plot", "{tmp}/missing"], "does not exist"),
    (["plot", "{tmp}"], "holds no training run"),
    (["plot", "{run}", "--by", "colour"], "unknown grouping 'colour'"),
    (["plot", "{run}", "--x", "time"], "unknown x axis 'time'"),
    (["replay"], "give a RUN folder or --baseline"),
    (["replay", "{run}", "--baseline", "greedy,nope"], "unknown baseline 'nope'"),
    (["replay", "{run}", "--baseline", "greedy", "--gif"], "--gif animates one team"),
    (["replay", "--baseline", "nope"], "unknown baseline 'nope'"),
    (["replay", "--baseline", "greedy", "--episode", "-1"], "--episode must be in"),
    (["replay", "{tmp}/missing"], "does not exist"),
    (["replay", "{tmp}"], "is not a run folder"),
    (["replay", "{run}", "--case", "3v5"], "--case and --preset do not apply"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, run_dir, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path, run=run_dir) for a in argv]
    code, out, err = run(argv + ["--out", str(tmp_path / "x.png")], capsys)
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], err
    assert not (tmp_path / "x.png").exists()


def test_help(capsys):
    for argv in (["plot", "--help"], ["replay", "--help"]):
        code, out, _ = run(argv, capsys)
        assert code == 0 and "Usage" in out
