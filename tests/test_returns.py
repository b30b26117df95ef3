"""n-step transitions (maddpg.n_step), worked by hand."""

import pytest
import torch

from mrpm_cli.config import build_config
from mrpm_cli.learners.returns import n_step_transitions
from mrpm_cli.learners.trainer import Trainer


def _episode(ended_at: int | None):
    """One episode of 4 steps, 2 defenders; obs[k] = k. Defender 1 is damaged in step index
    1 (its rewards after are 0). ``ended_at``: the step index in which every intruder is done
    (terminal for the running defender, later steps not live); None: the time limit."""
    obs = torch.arange(5.0).reshape(1, 5, 1, 1).expand(1, 5, 2, 1)
    rewards = torch.tensor([[[1.0, 10.0], [2.0, 20.0], [3.0, 0.0], [4.0, 0.0]]])
    terminal = torch.zeros(1, 4, 2, dtype=torch.bool)
    terminal[0, 1, 1] = True
    live = torch.ones(1, 4, dtype=torch.bool)
    if ended_at is not None:
        terminal[0, ended_at, 0] = True
        live[0, ended_at + 1:] = False
    return obs, rewards, terminal, live


def test_three_step_returns_by_hand():
    obs, rewards, terminal, live = _episode(None)
    r, nxt, done, m = n_step_transitions(obs, rewards, terminal, live, n=3, gamma=0.5)
    # defender 0 never terminates: windows of 3, 3, 2, 1 steps (the time limit cuts them)
    torch.testing.assert_close(r[0, :, 0], torch.tensor([1 + 1 + 0.75, 2 + 1.5 + 1, 3 + 2, 4.0]))
    assert m[0].tolist() == [3, 3, 2, 1] and done[0, :, 0].tolist() == [0, 0, 0, 0]
    assert nxt[0, :, 0, 0].tolist() == [3, 4, 4, 4]  # obs[s + m]: a cut window bootstraps
    # defender 1: its rewards stop after the step it was damaged in, and no bootstrap
    assert r[0, 0, 1] == 10 + 0.5 * 20 and r[0, 1, 1] == 20
    assert done[0, :2, 1].tolist() == [1, 1]


def test_a_terminal_end_cuts_the_window():
    obs, rewards, terminal, live = _episode(ended_at=2)
    r, nxt, done, m = n_step_transitions(obs, rewards, terminal, live, n=3, gamma=0.5)
    assert m[0, :3].tolist() == [3, 2, 1]
    torch.testing.assert_close(r[0, :3, 0], torch.tensor([2.75, 3.5, 3.0]))
    assert done[0, :3, 0].tolist() == [1, 1, 1]


def test_one_step_is_the_plain_transition():
    obs, rewards, terminal, live = _episode(None)
    r, nxt, done, m = n_step_transitions(obs, rewards, terminal, live, n=1, gamma=0.95)
    assert torch.equal(r, rewards) and torch.equal(nxt, obs[:, 1:])
    assert torch.equal(done, terminal.float()) and (m == 1).all()
    with pytest.raises(ValueError):
        n_step_transitions(obs, rewards, terminal, live, n=0, gamma=0.95)


def test_trainer_stores_n_step_rows():
    cfg = build_config("smoke", overrides=["train.method=maddpg", "maddpg.n_step=5"])
    trainer = Trainer(cfg, torch.device("cpu"))
    trainer.step()
    buf = trainer.learner.pg.buffer
    h = buf.horizon[: len(buf)]
    assert h.max() == 5 and h.min() >= 1 and (h == 5).float().mean() > 0.5
    trainer.learner.pg.update(torch.Generator().manual_seed(0))  # the gamma^m target runs
