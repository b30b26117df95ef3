"""The committed results (results/): every run folder loads as mrpm evaluate would load it."""

import json
from pathlib import Path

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


def test_table4_rows_agree_with_their_run_folders():
    table = json.loads((RESULTS / "table4.json").read_text())
    assert table["rows"] and set(table["paper"]) == {"2v3", "3v5"}
    root = RESULTS.parent
    listed = set()
    for row in table["rows"]:
        run = root / row["run"]
        assert not Path(row["run"]).is_absolute() and run.is_dir(), row["run"]
        result = json.loads((run / "result.json").read_text())
        ev = result["eval"]
        for key in ("episodes", "successes", "success_rate", "ci_low", "ci_high"):
            assert row[key] == ev[key], (row["run"], key)
        assert row["case"] == result["job"]["case"] and row["method"] == result["job"]["method"]
        listed.add(run)
    assert listed == set(RUNS)  # every committed run is in the table
