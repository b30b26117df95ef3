"""The committed results (results/): every run folder loads as mrpm evaluate would load it."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mrpm_cli.runs.training import best_team_policy, load_run_config

RESULTS = Path(__file__).parent.parent / "results"
RUNS = sorted(p.parent for p in RESULTS.glob("*/runs/*/result.json"))


@pytest.mark.parametrize("run", RUNS, ids=[r.name for r in RUNS])
def test_committed_run_loads_and_its_result_is_consistent(run):
    result = json.loads((run / "result.json").read_text())
    ev = result["eval"]
    assert ev["episodes"] == 100000 and ev["successes"] == round(ev["success_rate"] * 100000)
    assert ev["ci_low"] <= ev["success_rate"] <= ev["ci_high"]
    cfg = load_run_config(run)
    assert result["job"]["case"] == f"{cfg.scene.n_def}v{cfg.scene.n_int}"
    if "train" in result:  # a learned run: its x* fits the run's networks
        t = cfg.train  # all generations, or fewer where a wall-time or env-step cap ended it
        assert result["train"]["generations"] == t.generations or (
            result["train"]["generations"] < t.generations and (
                t.max_minutes > 0 and result["train"]["wall_time"] >= 60 * t.max_minutes
                or t.max_env_steps > 0 and result["train"]["env_steps"] >= t.max_env_steps))
        _, policy = best_team_policy(run, torch.device("cpu"))
        assert callable(policy)


FIELDS = {"case", "method", "variant", "seed", "preset", "run", "episodes", "eval_seed",
          "successes", "success_rate", "ci_low", "ci_high", "train_minutes", "env_steps",
          "grad_updates", "vs_assign"}
TABLE4_SWEEPS = ("ceiling", "assign-tuned", "compare-55min", "ablate-2v3-210gen", "ablate-3v5-150gen",
                 "curriculum-3v5", "plan-2v3")


def _table4():
    spec = importlib.util.spec_from_file_location("table4", RESULTS / "table4.py")
    table4 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(table4)
    return table4


def identity(result: dict) -> tuple:
    job = result["job"]
    preset = job.get("preset") if job.get("preset") in _table4().RECIPES else None
    return (job["case"], job["method"], job["variant"], job["seed"] if "train" in result else None,
            preset)


def test_table4_rows_agree_with_their_run_folders():
    table = json.loads((RESULTS / "table4.json").read_text())
    assert table["rows"] and set(table["paper"]) == {"2v3", "3v5"}
    root = RESULTS.parent
    listed = set()
    for row in table["rows"]:
        assert set(row) == FIELDS, row
        run = root / row["run"]
        assert not Path(row["run"]).is_absolute() and run.is_dir(), row["run"]
        result = json.loads((run / "result.json").read_text())
        ev, train = result["eval"], result.get("train")
        for field in ("episodes", "successes", "success_rate", "ci_low", "ci_high"):
            assert row[field] == ev[field], (row["run"], field)
        assert row["eval_seed"] == ev["seed"]
        assert (row["case"], row["method"], row["variant"], row["seed"], row["preset"]) == identity(result)
        if row["preset"] and train and any(run.parent.glob("*-assign/result.json")):
            _check_paired(row, root)  # a recipe's run: paired with its sweep's assign
        if train:
            assert (row["env_steps"], row["grad_updates"]) == (train["env_steps"], train["grad_updates"])
            assert row["train_minutes"] == round(train["wall_time"] / 60, 1)
        listed.add(identity(result))
    # every run of the Table 4 sweeps is a row (the ablation's full-reward runs are copies
    # of the compare sweep's MRPM runs, so one row stands for both)
    for sweep in TABLE4_SWEEPS:
        for result_file in (RESULTS / sweep).glob("runs/*/result.json"):
            assert identity(json.loads(result_file.read_text())) in listed, result_file


def _bits(run: Path) -> np.ndarray:
    """A run folder's committed success bits, which must count its committed successes."""
    ev = json.loads((run / "result.json").read_text())["eval"]
    bits = np.unpackbits(np.load(run / "successes.npy"))[:ev["episodes"]].astype(bool)
    assert int(bits.sum()) == ev["successes"], run
    return bits


def _check_paired(row: dict, root: Path) -> None:
    """The row's McNemar test against assign, made again from both folders' success bits."""
    from mrpm_cli.evaluation import paired_test

    v = row["vs_assign"]
    assert v is not None, row["run"]
    against = root / v["against"]
    assert against.parent == (root / row["run"]).parent  # assign of the same sweep
    other = json.loads((against / "result.json").read_text())
    assert other["job"]["method"] == "assign" and other["eval"]["seed"] == row["eval_seed"]
    again = paired_test(_bits(root / row["run"]), _bits(against)).to_dict()
    assert {k: v[k] for k in again} == again


def test_the_docs_show_the_tables_of_table4_json():
    """README.md and docs/results.md hold exactly the tables table4.py makes of table4.json."""
    table4 = _table4()
    table = json.loads((RESULTS / "table4.json").read_text())
    for file, name, write in table4.BLOCKS:
        assert table4.block((RESULTS.parent / file).read_text(), name) == write(table), (file, name)


TRANSFER = sorted((RESULTS / "transfer-2v3").glob("*.json"))


@pytest.mark.parametrize("summary", TRANSFER, ids=[s.stem for s in TRANSFER])
def test_transfer_summaries_agree_with_their_evaluation_folders(summary):
    report = json.loads(summary.read_text())
    folder = summary.with_suffix("")  # entity-3v5.json: the evaluation folder entity-3v5/
    cfg = load_run_config(folder)
    assert report["case"] == f"{cfg.scene.n_def}v{cfg.scene.n_int}" == summary.stem.split("-")[-1]
    assert (report["episodes"], report["seed"]) == (cfg.eval.episodes, cfg.eval.seed) == (100000, 0)
    assert report["successes"] == round(report["success_rate"] * report["episodes"])


def test_scene_rows_agree_with_their_evaluation_folders():
    """table4.json's scenes rows: one per results/scenes/ summary, each evaluation folder
    played the case and scene its name says, its success bits count its successes, and
    every paired test against `assign` is made again from the bits."""
    from mrpm_cli.evaluation import paired_test

    scenes = _table4().scenes
    table = json.loads((RESULTS / "table4.json").read_text())
    summaries = sorted((RESULTS / "scenes").glob("*.json"))
    assert len(table["scenes"]) == len(summaries)
    root = RESULTS.parent
    for row in table["scenes"]:
        folder = root / row["folder"]
        report = json.loads(folder.with_suffix(".json").read_text())
        assert scenes.parse(folder.name) == (row["policy"], row["case"], row["scene"])
        for field in ("episodes", "successes", "success_rate", "ci_low", "ci_high"):
            assert row[field] == report[field], (folder, field)
        cfg = load_run_config(folder)
        assert f"{cfg.scene.n_def}v{cfg.scene.n_int}" == row["case"] == report["case"]
        assert (cfg.eval.episodes, cfg.eval.seed) == (row["episodes"], row["eval_seed"])
        field = scenes.SCENES[row["scene"]][0]
        if field:  # the scene's changed field, as the folder's config played it
            section, _, rest = field.partition(".")
            key, _, value = rest.partition("=")
            played = getattr(getattr(cfg, section), key)
            assert str(played) == value or played == float(value), (folder, field)
        else:
            assert (cfg.scene.intruders, cfg.scene.evasion_gain) == ("proposed", 2.0), folder
        bits = np.unpackbits(np.load(folder / "successes.npy"))[:row["episodes"]].astype(bool)
        assert int(bits.sum()) == row["successes"], folder
        if row["vs_assign"]:
            against = root / row["vs_assign"]["against"]
            assert scenes.parse(against.name) == ("assign", row["case"], row["scene"])
            other = np.unpackbits(np.load(against / "successes.npy"))[:row["episodes"]].astype(bool)
            again = paired_test(bits, other).to_dict()
            assert {k: row["vs_assign"][k] for k in again} == again
        else:
            assert row["policy"] in scenes.BASELINES or not any(
                r["policy"] == "assign" and (r["case"], r["scene"]) == (row["case"], row["scene"])
                for r in table["scenes"]), folder


FULL = [RESULTS / "compare-55min/runs/3v5-mrpm-full-s0", RESULTS / "compare-55min/runs/2v3-mrpm-full-s0"]


@pytest.mark.slow  # 10^5 episodes each: 1-3 minutes on the 2-core machine
@pytest.mark.parametrize("run", FULL, ids=[r.name for r in FULL])
def test_committed_run_evaluates_to_its_committed_count(run):
    # today's evaluation path (value-major observations, batches side by side) against the
    # count the sweep committed: exact on the platform that made it, elsewhere at most 1 in
    # 10^4 episodes flipped by rounding (benchmarks/rounding.py lists them; results/README.md)
    from mrpm_cli.device import batch_workers
    from mrpm_cli.evaluation import evaluate_policy

    ev = json.loads((run / "result.json").read_text())["eval"]
    dev = torch.device("cpu")
    cfg, policy = best_team_policy(run, dev)
    summary, _ = evaluate_policy(cfg, lambda env: policy, ev["episodes"], ev["seed"], dev,
                                 quiet=True, workers=batch_workers(dev))
    assert abs(summary.successes - ev["successes"]) <= ev["episodes"] // 10_000
