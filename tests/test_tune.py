"""mrpm tune: an Optuna study whose trials are run folders; it resumes from its storage,
prunes a trial that cannot learn on its reported test fitness, writes a best preset that
mrpm train takes, and never plays an evaluation episode."""

import csv
import json
import sys

import pytest
import yaml

from mrpm_cli import rng
from mrpm_cli.cli.app import main
from mrpm_cli.runs.h5 import read_table

optuna = pytest.importorskip("optuna")

SMOKE = ["--preset", "smoke", "--set", "train.generations=2", "--set", "train.test_every=1",
         "--threads", "1", "-q"]


def _tune(args, capsys):
    code = main(["tune", *args, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def _space(tmp_path, text):
    path = tmp_path / "space.yaml"
    path.write_text(text)
    return path


def test_tune_finishes_resumes_and_its_best_preset_trains(tmp_path, capsys, monkeypatch):
    from mrpm_cli.scene.mrpe import MRPE

    played = []
    reset = MRPE.reset

    def recording(self, seeds, *args, **kwargs):
        played.append(seeds.clone())
        return reset(self, seeds, *args, **kwargs)

    def no_evaluation(*args, **kwargs):
        raise AssertionError("tuning asked for evaluation seeds")

    monkeypatch.setattr(MRPE, "reset", recording)
    monkeypatch.setattr(rng, "eval_seeds", no_evaluation)
    space = _space(tmp_path, "maddpg.lr_actor: {low: 1.0e-4, high: 1.0e-2, log: true}\n"
                             "net.layers: [2, 3]\n")
    out = tmp_path / "tune"
    args = ["--method", "mrpm", "--space", str(space), "--objective", "fitness",
            "--startup-trials", "2", "--out", str(out), *SMOKE]
    first = _tune([*args, "--trials", "3"], capsys)
    assert (first["trials"], first["complete"] + first["pruned"]) == (3, 3)
    stamps = {p.name: (p / "metrics.h5").stat().st_mtime_ns for p in (out / "runs").iterdir()}

    # a study killed in the middle of a trial leaves it running in the storage
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    stale = study.ask({"net.layers": optuna.distributions.CategoricalDistribution([2, 3])})
    assert stale.params == {"net.layers": stale.params["net.layers"]}

    second = _tune([*args, "--trials", "6"], capsys)
    assert second["requeued"] == 1 and second["failed"] == 1
    assert second["complete"] + second["pruned"] == 6 and second["trials"] == 7
    states = {r["trial"]: r["state"] for r in second["rows"]}
    assert states[stale.number] == "fail"
    requeued = [r for r in second["rows"] if r["trial"] == stale.number + 1][0]
    assert requeued["net.layers"] == stale.params["net.layers"]  # queued with its settings
    assert {p: (out / "runs" / p / "metrics.h5").stat().st_mtime_ns for p in stamps} == stamps
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 7 and set(rows[0]) >= {"trial", "state", "value", "maddpg.lr_actor",
                                              "net.layers", "run"}
    assert "| trial | state | fitness |" in (out / "trials.md").read_text()

    # every episode played was a training or test episode of the training seed (0)
    seeds = [int(s) for batch in played for s in batch]
    assert seeds and all(s >> 32 == 0 for s in seeds)

    best = out / "best.yaml"
    preset = yaml.safe_load(best.read_text())
    assert preset["maddpg"]["lr_actor"] == pytest.approx(second["best_params"]["maddpg.lr_actor"])
    assert preset["net"]["layers"] == second["best_params"]["net.layers"]
    run = tmp_path / "from-best"
    assert main(["train", "--preset", str(best), "-g", "1", "-q", "--out", str(run)]) == 0
    capsys.readouterr()
    assert yaml.safe_load((run / "config.yaml").read_text())["net"] == preset["net"]


def test_a_setting_that_cannot_learn_is_pruned_on_its_test_fitness(tmp_path, capsys):
    """Two trials that learn (100 MADDPG updates per generation), then one that cannot (no
    update: x_PG stays its initial actor): its test fitness falls below the median of the
    learners' at the same generation, and the median pruner stops it there."""
    out = tmp_path / "tune"
    space = _space(tmp_path, "maddpg.updates_per_generation: [0, 100]\n")
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(study_name="tune", storage=storage, direction="maximize")
    for updates in (100, 100, 0):
        study.enqueue_trial({"maddpg.updates_per_generation": updates})
    summary = _tune(["--preset", "easy1v1", "--method", "maddpg", "--space", str(space),
                     "--trials", "3", "--objective", "fitness", "--startup-trials", "2",
                     "--storage", storage, "--out", str(out), "--set", "train.generations=6",
                     "--set", "train.test_every=3", "--set", "train.test_episodes=64",
                     "--threads", "1", "-q"], capsys)
    states = [(r["maddpg.updates_per_generation"], r["state"]) for r in summary["rows"]]
    assert states == [(100, "complete"), (100, "complete"), (0, "pruned")]
    trials = optuna.load_study(study_name="tune", storage=storage).trials
    learner, frozen = trials[0].intermediate_values, trials[2].intermediate_values
    step = max(frozen)
    assert frozen[step] < learner[step]
    assert summary["rows"][2]["generations"] == step < 6
    cols, _ = read_table(out / "runs" / "trial-0002" / "metrics.h5")
    assert cols["test_fitness"][step - 1] == pytest.approx(frozen[step])
    assert summary["best_params"] == {"maddpg.updates_per_generation": 100}


@pytest.mark.parametrize("text, message", [
    ("", "names no option"),
    ("{}\n", "names no option"),
    ("[1, 2]\n", "names no option"),
    ("maddpg.lr_actr: [1.0e-3]\n", "unknown key 'maddpg.lr_actr'"),
    ("maddpg.lr_actor: [-1]\n", "maddpg learning rates must be positive"),
    ("maddpg.lr_actor: {low: 1.0e-2, high: 1.0e-4}\n", "low < high"),
    ("maddpg.lr_actor: {low: 0, high: 1, log: true}\n", "a log range needs low > 0"),
    ("net.layers: 3\n", "must be a list of choices or {low: L, high: H}"),
    ("net.layers: [2\n", "is not readable YAML"),
])
def test_bad_search_space_is_one_line_exit_2_and_writes_nothing(text, message, tmp_path,
                                                                capsys):
    space = _space(tmp_path, text)
    out = tmp_path / "tune"
    assert main(["tune", "--preset", "smoke", "--space", str(space), "--trials", "2",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mrpm: error: ") and err.count("\n") == 1 and message in err, err
    assert not out.exists()


def test_bad_storage_objective_and_missing_extra(tmp_path, capsys, monkeypatch):
    space = _space(tmp_path, "net.layers: [2, 3]\n")
    out = tmp_path / "tune"
    base = ["tune", "--preset", "smoke", "--space", str(space), "--trials", "1",
            "--out", str(out)]
    for extra, message in ((["--storage", "sqlite:////no/such/folder/t.db"],
                            "the study's storage"),
                           (["--storage", "tune.db"], "is not a database URL"),
                           (["--objective", "reward"], "unknown objective 'reward'"),
                           (["--space", str(tmp_path / "none.yaml")], "not found")):
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("mrpm: error: ") and err.count("\n") == 1 and message in err, err
        assert not out.exists()
    monkeypatch.setitem(sys.modules, "optuna", None)
    assert main(base) == 2
    assert capsys.readouterr().err == ("mrpm: error: mrpm tune needs Optuna: pip install "
                                       "'mrpm[tune]'\n")
