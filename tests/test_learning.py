"""MADDPG and MRPM learn to intercept a single intruder (presets/easy1v1.yaml) far better
than their untrained teams: 1.5-3 minutes each on the 2-core machine, so marked slow
(`python -m pytest -m slow`); the default suite's learning checks are the PPO ones in
test_ppo.py and the smoke runs of every method."""

import pytest
import torch

from mrpm_cli.config import build_config
from mrpm_cli.learners.trainer import Trainer


@pytest.mark.slow
@pytest.mark.parametrize("method, overrides", [
    ("mrpm", []),
    ("maddpg", ["maddpg.updates_per_generation=400"]),
])
def test_learners_learn_to_intercept(method, overrides):
    cfg = build_config("easy1v1", overrides=[f"train.method={method}", *overrides])
    trainer = Trainer(cfg, torch.device("cpu"))
    untrained_sr = trainer.test()[0]  # the initial candidates, 200 test episodes
    for _ in range(cfg.train.generations):
        row = trainer.step()
    trained_sr = row["test_success_rate"]
    assert trained_sr >= 0.25 and trained_sr >= untrained_sr + 0.15, (untrained_sr, trained_sr)
