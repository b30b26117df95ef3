"""--grid on compare and ablate: the product of settings per method and seed, one row and
one curve per grid point, reuse, unchanged names without a grid, and bad input."""

import csv
import json
from pathlib import Path

import pytest

from mrpm_cli.cli.app import main
from mrpm_cli.experiments.grid import grid_label, grid_suffix, parse_grid
from mrpm_cli.experiments.jobs import Job, finished_result

RESULTS = Path(__file__).resolve().parents[1] / "results"
GRID = ["--grid", "maddpg.lr_actor=1e-3,3e-4", "--grid", "net.layers=2,3"]
FAST = ["--preset", "smoke", "--set", "train.generations=2", "--episodes", "24", "--threads", "1",
        "-q"]


def test_grid_points_labels_and_suffixes():
    points = parse_grid(["maddpg.lr_actor=1e-3,3e-4", "net.layers=2,3"])
    assert points == [("maddpg.lr_actor=1e-3", "net.layers=2"),
                      ("maddpg.lr_actor=1e-3", "net.layers=3"),
                      ("maddpg.lr_actor=3e-4", "net.layers=2"),
                      ("maddpg.lr_actor=3e-4", "net.layers=3")]
    assert grid_label(points[2]) == "lr_actor=3e-4 layers=2"
    assert grid_suffix(points[2]) == "-lr_actor=3e-4-layers=2"
    # keys that share a name keep their sections
    assert grid_suffix(("maddpg.batch_size=32", "ppo.minibatch=64")) == \
        "-batch_size=32-minibatch=64"
    assert grid_label(("maddpg.n_step=1", "train.n_step=2")) == "maddpg.n_step=1 train.n_step=2"
    assert parse_grid(None) == [()] and grid_suffix(()) == ""
    job = Job("2v3", "mrpm", "full", 0, 24, grid=points[2])
    assert job.name == "2v3-mrpm-full-s0-lr_actor=3e-4-layers=2"
    assert job.config().maddpg.lr_actor == 3e-4 and job.config().net.layers == 2


def test_compare_grid_rows_curves_and_reuse(tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["compare", "--methods", "mrpm,greedy", "--seeds", "1", *GRID, "--out", str(out),
            "--logger", "tensorboard", *FAST]
    assert main(argv + ["--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    names = sorted(p.name for p in (out / "runs").iterdir())
    assert names == ["2v3-greedy", "2v3-mrpm-full-s0-lr_actor=1e-3-layers=2",
                     "2v3-mrpm-full-s0-lr_actor=1e-3-layers=3",
                     "2v3-mrpm-full-s0-lr_actor=3e-4-layers=2",
                     "2v3-mrpm-full-s0-lr_actor=3e-4-layers=3"]
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert [(r["row"], r["grid"]) for r in rows] == [
        ("MRPM", "lr_actor=1e-3 layers=2"), ("MRPM", "lr_actor=1e-3 layers=3"),
        ("MRPM", "lr_actor=3e-4 layers=2"), ("MRPM", "lr_actor=3e-4 layers=3"),
        ("greedy", "")]
    assert "| MRPM | lr_actor=3e-4 layers=2 | 1 |" in (out / "table.md").read_text()
    assert summary["figures"] == [str(out / "curves-2v3.png")]
    from mrpm_cli.figures import group_runs

    runs = [out / "runs" / n for n in names[1:]]
    grids = {r: r.name.split("s0-")[1].replace("-l", " l") for r in runs}
    assert list(group_runs(runs, "method", grids)) == [
        "MRPM lr_actor=1e-3 layers=2", "MRPM lr_actor=1e-3 layers=3",
        "MRPM lr_actor=3e-4 layers=2", "MRPM lr_actor=3e-4 layers=3"]
    layers = {n: int((out / "runs" / n / "config.yaml").read_text().split("layers: ")[1][0])
              for n in names[1:]}
    assert sorted(layers.values()) == [2, 2, 3, 3]
    assert all((out / "runs" / n / "tensorboard").is_dir() for n in names[1:])
    stamps = {n: (out / "runs" / n / "result.json").stat().st_mtime_ns for n in names}

    assert main(argv) == 0  # again: every run reused, nothing trained or evaluated
    capsys.readouterr()
    assert stamps == {n: (out / "runs" / n / "result.json").stat().st_mtime_ns for n in names}


def test_ablate_grid(tmp_path, capsys):
    out = tmp_path / "ablate"
    assert main(["ablate", "--rewards", "u,full", "--seeds", "1", "--grid", "net.layers=2,3",
                 "--logger", "tensorboard", "--out", str(out), *FAST]) == 0
    capsys.readouterr()
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert [(r["row"], r["grid"]) for r in rows] == [
        ("MRPM-u", "layers=2"), ("MRPM-u", "layers=3"), ("MRPM-full", "layers=2"),
        ("MRPM-full", "layers=3")]
    assert (out / "runs" / "2v3-mrpm-u-s0-layers=3" / "tensorboard").is_dir()


@pytest.mark.parametrize("grid, message", [
    ("maddpg.lr_actr=1e-3,3e-4", "unknown key 'maddpg.lr_actr'"),
    ("nett.layers=2", "unknown section 'nett'"),
    ("maddpg.lr_actor=fast", "maddpg.lr_actor must be a number"),
    ("maddpg.lr_actor=1e-3,-1", "maddpg learning rates must be positive"),
    ("net.layers", "must look like SECTION.KEY=V1,V2"),
    ("net.layers=", "must look like SECTION.KEY=V1,V2"),
    ("train.method=de,mrpm", "the sweep sets it itself (use --methods)"),
    ("net.layers=2,2", "lists a value twice"),
    ("scene.arena=1/2", "may not hold"),
])
@pytest.mark.parametrize("command", ["compare", "ablate"])
def test_bad_grid_is_one_line_exit_2_and_writes_nothing(command, grid, message, tmp_path,
                                                        capsys):
    out = tmp_path / "sweep"
    assert main([command, "--preset", "smoke", "--seeds", "1", "--grid", grid,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mrpm: error: ") and err.count("\n") == 1 and message in err, err
    assert not out.exists()


def test_a_grid_key_twice_is_refused(capsys):
    assert main(["compare", "--preset", "smoke", "--grid", "net.layers=2",
                 "--grid", "net.layers=3"]) == 2
    assert "is given twice" in capsys.readouterr().err


@pytest.mark.parametrize("sweep", sorted(p.parent.name for p in RESULTS.glob("*/results.json")))
def test_committed_sweeps_still_reuse_their_runs(sweep):
    """Jobs as a sweep without --grid makes them (no grid, any logger) are the committed
    runs' jobs: their folders keep their names and their results are reused."""
    stored = json.loads((RESULTS / sweep / "results.json").read_text())["results"]
    assert stored
    for result in stored:
        fields = {**result["job"], "overrides": tuple(result["job"]["overrides"]),
                  "logger": "tensorboard"}  # how a run is watched is not what it is
        job = Job(**fields)
        assert job.name == result["name"]
        assert finished_result(RESULTS / sweep, job) is not None, job.name
