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
        assert result["train"]["generations"] == cfg.train.generations
        _, policy = best_team_policy(run, torch.device("cpu"))
        assert callable(policy)
