"""Actors as residuals on a scripted prior (net.prior)."""

import pytest
import torch

from mrpm_cli import rng
from mrpm_cli.config import ConfigError, build_config
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.policies.networks import TeamActors, team_policy
from mrpm_cli.policies.prior import add_residual, make_prior, with_prior
from mrpm_cli.policies.scripted import make_scripted
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play
from train_runs import assert_resume_equals_one_go

PRIOR = ["net.prior=assign", "maddpg.batch_size=32"]


def test_the_commands_add_and_the_sum_is_clipped_to_norm_one():
    prior = torch.tensor([[0.0, 0.0, 0.0, 0.6, 0.0],    # command (0.6, 0)
                          [0.0, 0.0, 0.0, 1.0, 0.0]])   # command (1, 0)
    residual = torch.tensor([[0.9, 0.1, 0.5, 0.5, 0.3],  # (0, 0.8): the sum (0.6, 0.8)
                             [1.0, 0.0, 0.2, 0.2, 0.0]])  # (0, 1): the sum (1, 1) / sqrt 2
    s = 2 ** -0.5
    expected = torch.tensor([[0.8, 0.0, 0.0, 0.6, 0.3], [s, 0.0, 0.0, s, 0.0]])
    torch.testing.assert_close(add_residual(prior, residual, 1.0), expected)
    # at scale 0.5 the actor's (0, 1) moves the prior's (1, 0) to (1, 0.5) / |(1, 0.5)|
    half = add_residual(prior[1:], residual[1:], 0.5)
    torch.testing.assert_close(half[0, [0, 3]], torch.tensor([0.5, 1.0]) / 1.25 ** 0.5)


def test_a_team_that_adds_nothing_plays_the_prior_exactly():
    cfg = build_config("smoke", case="2v3", overrides=["net.prior=assign"])
    env = MRPE(cfg.scene, torch.device("cpu"))
    actors = TeamActors.from_config(1, cfg.scene, cfg.net)
    actors.load_flat(torch.zeros_like(actors.flat()))  # every output sigmoid(0) = 0.5
    seeds = rng.train_seeds(0, 0, 24)
    mine = play(env, with_prior(team_policy(actors, 0), make_prior(cfg.net, cfg.scene)),
                seeds, cfg.reward, record=True)
    assign = play(env, make_scripted("assign", cfg.scene), seeds, cfg.reward, record=True)
    assert torch.equal(mine.success, assign.success)
    torch.testing.assert_close(mine.record.actions[..., :4], assign.record.actions[..., :4],
                               atol=1e-5, rtol=0)


def test_the_last_layer_starts_small_under_a_prior():
    plain = TeamActors.from_config(1, *_sections(), generator=torch.Generator().manual_seed(0))
    prior = TeamActors.from_config(1, *_sections("net.prior=assign"),
                                   generator=torch.Generator().manual_seed(0))
    last = plain.mlp.layers - 1
    torch.testing.assert_close(prior.mlp.weight(last), 0.1 * plain.mlp.weight(last))
    torch.testing.assert_close(prior.mlp.weight(0), plain.mlp.weight(0))


def _sections(*sets):
    cfg = build_config("smoke", overrides=list(sets))
    return cfg.scene, cfg.net


def test_buffer_rows_carry_the_prior_at_obs_and_at_next_obs():
    # x_PG alone and without noise: every stored action is the prior plus x_PG's output
    cfg = build_config("smoke", case="2v3", overrides=[*PRIOR, "train.method=maddpg",
                                                        "maddpg.noise_std=0", "maddpg.n_step=3"])
    trainer = Trainer(cfg, torch.device("cpu"))
    actor = TeamActors.from_config(1, cfg.scene, cfg.net)
    actor.load_state_dict(trainer.pg.actor.state_dict())  # before any update
    trainer.step()
    buf = trainer.pg.buffer
    n = len(buf)
    obs, prior, next_prior = buf.obs[:n], buf.prior[:n], buf.next_prior[:n]
    with torch.no_grad():
        expected = add_residual(prior, actor.forward_team(obs, 0), 1.0)
    torch.testing.assert_close(buf.actions[:n], expected, atol=1e-5, rtol=0)
    # rows are an episode's live steps in order: row r's next_obs is row r + m's obs
    m = buf.horizon[:n].long()
    rows = torch.arange(n)
    later = (rows + m).clamp(max=n - 1)
    same = (buf.next_obs[:n] == obs[later]).flatten(1).all(1)
    assert int(same.sum()) > 0.9 * n
    assert torch.equal(next_prior[same], prior[later[same]])
    assert float(prior.abs().sum()) > 0  # assign moves the defenders


def test_resume_under_a_prior_equals_one_go(tmp_path, capsys):
    assert_resume_equals_one_go(PRIOR, tmp_path, capsys)


@pytest.mark.parametrize("sets, message", [
    (["net.prior=oracle"], "unknown net.prior 'oracle'"),
    (["net.prior=assign", "net.prior_scale=0"], "net.prior_scale must be positive"),
    (["net.prior=assign", "maddpg.demo_episodes=4"], "maddpg.demo_episodes needs net.prior: none"),
])
def test_bad_prior_settings(sets, message):
    with pytest.raises(ConfigError, match=message):
        build_config("smoke", overrides=sets)
