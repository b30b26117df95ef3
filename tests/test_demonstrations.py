"""Learning from a scripted teacher's demonstrations (maddpg.demo_episodes, bc_weight)."""

import pytest
import torch

from mrpm_cli.config import ConfigError, build_config
from mrpm_cli.learners.maddpg import MADDPG, _Prepared
from mrpm_cli.learners.buffer import Batch
from mrpm_cli.learners.trainer import Trainer
from train_runs import assert_resume_equals_one_go

DEMO = ["train.method=mrpm", "maddpg.demo_episodes=6", "maddpg.demo_batch=8",
        "maddpg.bc_weight=1", "maddpg.batch_size=32"]


def _trainer(*sets: str) -> Trainer:
    return Trainer(build_config("smoke", overrides=[*DEMO, *sets]), torch.device("cpu"))


def test_the_teacher_fills_a_fixed_buffer_with_every_live_step_and_counts_its_steps(monkeypatch):
    trainer = _trainer()
    demos = trainer.pg.demos
    seen = {}
    original = Trainer._transitions

    def spy(self, res):
        seen["res"] = res
        return original(self, res)

    monkeypatch.setattr(Trainer, "_transitions", spy)
    again = _trainer()
    res = seen["res"]
    # one row per scene step that still had a running defender, over the 6 episodes
    live_steps = int(res.terms.mask.any(-1).sum())
    assert len(demos) == demos.capacity == live_steps
    assert trainer.env_steps == int(res.final_state.end_step.sum()) > 0
    assert len(trainer.pg.buffer) == 0  # the replay buffer is x_PG's own
    assert torch.equal(demos.obs, again.pg.demos.obs)  # rebuilt identically (resume)
    assert torch.equal(demos.actions, again.pg.demos.actions)


def test_demonstration_rows_join_every_sample(monkeypatch):
    trainer = _trainer()
    sizes = []
    original = MADDPG._step

    def spy(self, p, generator, n_demo=0):
        sizes.append((p.batch.obs.shape[0], n_demo))
        return original(self, p, generator, n_demo)

    monkeypatch.setattr(MADDPG, "_step", spy)
    trainer.step()  # fills the buffer past the smoke preset's warm-up, then updates
    n = trainer.cfg.maddpg.updates_per_generation
    assert sizes == [(32 + 8, 8)] * n


class _FixedCritics:
    """Stands in for the critics: Q_i(o, a) = q_teacher, whatever the inputs."""

    def __init__(self, q):
        self.q = q

    def __call__(self, *args, **kwargs):
        return self.q


def test_q_filtered_cloning_loss_by_hand():
    m = _trainer().pg
    # 3 rows, 2 defenders; the last 2 rows are demonstrations
    teacher = torch.zeros(3, 2, 5)
    fresh = torch.zeros(3, 2, 5)
    fresh[1, 0, 0] = 0.5   # |err|^2 0.25, Q_teacher 2 > Q_pi 1: kept
    fresh[1, 1, :2] = 1.0  # |err|^2 2, Q_teacher 0 < Q_pi 1: filtered out
    fresh[2, 0, 4] = 0.3   # |err|^2 0.09, kept
    fresh[2, 1, 1] = 0.2   # |err|^2 0.04, kept, but the defender is dead: masked out
    fresh[0] = 9.0         # a replay row: never cloned
    q_pi = torch.ones(3, 2)
    q_teacher = torch.tensor([[2.0, 0.0], [3.0, 5.0]])
    mask = torch.tensor([[1.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    batch = Batch(torch.zeros(3, 2, 4), teacher, torch.zeros(3, 2), torch.zeros(3, 2, 4),
                  torch.zeros(3, 2), mask, torch.ones(3))
    p = _Prepared(batch, batch.obs, batch.next_obs, None, None, teacher)
    m.critics = _FixedCritics(q_teacher)
    loss = m._cloning_loss(p, fresh, q_pi, n_demo=2)
    assert abs(float(loss) - (0.25 + 0.09) / 2) < 1e-6


def _cloning_error(bc_weight: str, updates: int = 200) -> float:
    """Mean squared distance of x_PG's actions from the teacher's on the demonstrations
    after ``updates`` gradient steps."""
    trainer = _trainer(f"maddpg.bc_weight={bc_weight}", "maddpg.warmup=1")
    pg, demos = trainer.pg, trainer.pg.demos
    pg.buffer.add(demos.obs[:64], demos.actions[:64], demos.rewards[:64], demos.next_obs[:64],
                  demos.done[:64], demos.mask[:64], demos.horizon[:64])
    pg.updates(updates, trainer.gen)
    with torch.no_grad():
        a = pg.actor.forward_team(demos.obs, 0)
    return float((demos.mask[..., None] * (a - demos.actions) ** 2).sum() / demos.mask.sum())


def test_cloning_pulls_the_actor_toward_the_teacher():
    # measured: 1.06 untrained, 1.46 after 200 steps without cloning, 0.72 with weight 100
    assert _cloning_error("100") < 0.7 * _cloning_error("0")


def test_resume_with_demonstrations_equals_one_go(tmp_path, capsys):
    assert_resume_equals_one_go(DEMO[1:], tmp_path, capsys)


@pytest.mark.parametrize("setting, message", [
    ("maddpg.demo_teacher=oracle", "unknown maddpg.demo_teacher 'oracle'"),
    ("maddpg.demo_episodes=-1", "maddpg.demo_episodes"),
    ("maddpg.demo_batch=0", "maddpg.demo_batch"),
])
def test_bad_demonstration_settings(setting, message):
    with pytest.raises(ConfigError, match=message):
        build_config("smoke", overrides=[setting])
