"""MADDPG updates and the transitions the trainer feeds it."""

import copy

import pytest
import torch

from mrpm_cli.config import build_config
from mrpm_cli.learners.buffer import Batch
from mrpm_cli.learners.maddpg import MADDPG, project
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.rewards import variant_reward

CFG = build_config("smoke", overrides=["net.layers=2", "net.actor_width=8", "net.critic_width=8",
                                       "maddpg.batch_size=32"])


def _filled(rewards_for_dead: float, done: float = 0.0, seed: int = 0) -> MADDPG:
    g = torch.Generator().manual_seed(seed)
    m = MADDPG(CFG.scene, CFG.net, CFG.maddpg, torch.device("cpu"), g)
    T, nd, od = 64, CFG.scene.n_def, CFG.scene.obs_dim
    data = torch.Generator().manual_seed(1)
    obs = torch.rand(T, nd, od, generator=data)
    rewards = torch.rand(T, nd, generator=data)
    rewards[:, 1] = rewards_for_dead  # defender 1 is dead in every row
    mask = torch.ones(T, nd)
    mask[:, 1] = 0
    m.buffer.add(Batch(obs, torch.rand(T, nd, 5, generator=data), rewards, obs,
                       torch.full((T, nd), done), mask))
    return m


def test_dead_defenders_rows_do_not_change_the_update():
    a, b = _filled(0.0), _filled(1e6)
    la, lb = a.update(torch.Generator().manual_seed(2)), b.update(torch.Generator().manual_seed(2))
    assert la == lb
    for p, q in zip(a.critics.parameters(), b.critics.parameters()):
        torch.testing.assert_close(p, q)


def test_the_actor_step_leaves_the_critics_gradients_as_the_critic_step_made_them():
    # the actor's loss goes through the critics with their weights frozen: it computes no
    # critic weight gradients (that work was discarded anyway) and leaves them trainable
    m = _filled(0.0)
    made = {}
    step = m.critic_opt.step

    def spy():
        made["grads"] = [p.grad.clone() for p in m.critics.parameters()]
        step()

    m.critic_opt.step = spy
    m.update(torch.Generator().manual_seed(2))
    for g, p in zip(made["grads"], m.critics.parameters()):
        assert p.requires_grad and torch.equal(g, p.grad)
    assert all(p.grad is not None for p in m.actor.parameters())


def test_termination_cuts_the_bootstrap():
    m = _filled(0.0, done=1.0)
    batch = m.buffer.sample(16, torch.Generator().manual_seed(0))
    with torch.no_grad():
        next_a = torch.sigmoid(m.actor_target.logits(batch.next_inputs[None])[0])
        y = batch.rewards + CFG.maddpg.gamma * (1 - batch.done) * m.critic_target(batch.next_inputs, next_a)
    torch.testing.assert_close(y, batch.rewards)


def _one_generation(cfg):
    """A trainer after one generation, and that generation's stored episodes."""
    trainer = Trainer(cfg, torch.device("cpu"))
    seen = {}
    remember = trainer.learner.remember

    def spy(played):
        seen["res"] = played.results
        remember(played)

    trainer.learner.remember = spy
    trainer.step()
    return trainer, seen


def test_trainer_stores_every_live_step_with_its_final_reward():
    cfg = build_config("smoke", overrides=["train.method=maddpg",
                                           "maddpg.episodes_per_generation=3"])
    trainer, seen = _one_generation(cfg)
    res, buf = seen["res"], trainer.learner.pg.buffer
    live = res.terms.mask.any(-1)
    assert len(buf) == int(live.sum())
    reward = variant_reward(res.terms, cfg.reward.variant)[live]
    torch.testing.assert_close(buf.rewards[: len(buf)], reward)
    torch.testing.assert_close(buf.mask[: len(buf)], res.terms.mask[live].float())
    # the next inputs of a stored step are those of the observation after it
    torch.testing.assert_close(buf.next_inputs[0], res.record.obs[0, 1])
    # a time-limit cut is not a termination: no row ends unless a defender died or all
    # intruders were done
    assert int(buf.done[: len(buf)].sum()) == int(res.record.terminal[live].sum())


def test_n_step_rows_bootstrap_with_gamma_to_the_m():
    m = _filled(0.0)
    m.buffer.horizon[: len(m.buffer)] = 3.0
    batch = m.buffer.sample(CFG.maddpg.batch_size, torch.Generator().manual_seed(5))
    with torch.no_grad():
        next_a = torch.sigmoid(m.actor_target.logits(batch.next_inputs[None])[0])
        y = batch.rewards + CFG.maddpg.gamma ** 3 * (1 - batch.done) * m.critic_target(
            batch.next_inputs, next_a)
        q = m.critics(batch.inputs, batch.actions)
        want = (batch.mask * (q - y) ** 2).sum() / batch.mask.sum()
    got = m.update(torch.Generator().manual_seed(5))["critic_loss"]
    assert abs(got - float(want)) < 1e-5 * max(1.0, float(want))


@pytest.mark.parametrize("sets", [["net.ego_frame=true", "net.sort_intruders=true",
                                   "net.polar_inputs=true", "net.intercept_inputs=true",
                                   "maddpg.n_step=3"],
                                  ["net.ego_frame=true", "net.velocity_commands=true",
                                   "net.encoder=entity", "net.polar_inputs=true"]])
def test_stored_inputs_equal_recomputed_ones(sets):
    # every row's inputs, next inputs and frames, as the rollout computed them, equal the
    # features of the recorded observations; the stored actions are the played ones turned
    # into the critics' frame
    cfg = build_config("smoke", overrides=["train.method=maddpg", "maddpg.episodes_per_generation=3",
                                           *sets])
    trainer, seen = _one_generation(cfg)
    res, buf, f = seen["res"], trainer.learner.pg.buffer, trainer.features
    live = res.terms.mask.any(-1)
    n, m = len(buf), cfg.maddpg.n_step
    x, frame = f.inputs(res.record.obs[:, :-1][live])
    torch.testing.assert_close(buf.inputs[:n], x)
    torch.testing.assert_close(buf.frame[:n], frame)
    torch.testing.assert_close(buf.actions[:n], f.commands.to_ego(res.record.actions[live], frame))
    # episode 0's rows come first; row r's next inputs are those m steps on (within it)
    steps = int(live[0].sum())
    x0, frame0 = f.inputs(res.record.obs[0])
    for r in range(steps):
        ahead = min(r + m, steps)
        torch.testing.assert_close(buf.next_inputs[r], x0[ahead])
        torch.testing.assert_close(buf.next_frame[r], frame0[ahead])


def _episodes_played(monkeypatch, method: str, *sets: str) -> int:
    """How many training episodes one generation of ``method`` plays in its scene batch
    (smoke preset: n_p = 4, K = 2, 3 exploration episodes)."""
    import mrpm_cli.learners.trainer as trainer_module

    cfg = build_config("smoke", overrides=[f"train.method={method}", "train.episodes_per_team=2",
                                           "maddpg.episodes_per_generation=3", *sets])
    seen = []
    real_play = trainer_module.play
    monkeypatch.setattr(trainer_module, "play", lambda env, policy, seeds, *a, **k: seen.append(
        len(seeds)) or real_play(env, policy, seeds, *a, **k))
    trainer = Trainer(cfg, torch.device("cpu"))
    trainer.step()
    assert trainer.env_steps >= seen[0]  # every episode played at least one step
    return seen[0]


def test_maddpg_alone_plays_as_many_episodes_as_mrpm(monkeypatch):
    # MRPM: 2 n_p K = 16 parent and trial episodes + 3 of x_PG; MADDPG plays all 19 with x_PG
    assert _episodes_played(monkeypatch, "mrpm") == 19
    assert _episodes_played(monkeypatch, "mrpm-we") == 19
    assert _episodes_played(monkeypatch, "maddpg") == 19
    assert _episodes_played(monkeypatch, "maddpg", "train.equal_episodes=false") == 3
    assert _episodes_played(monkeypatch, "de") == 16


def _td3(*sets: str) -> MADDPG:
    cfg = build_config("smoke", overrides=["net.layers=2", "net.actor_width=8", "net.critic_width=8",
                                           "maddpg.batch_size=32", "maddpg.twin_critics=true", *sets])
    g = torch.Generator().manual_seed(0)
    m = MADDPG(cfg.scene, cfg.net, cfg.maddpg, torch.device("cpu"), g)
    data = torch.Generator().manual_seed(1)
    T, nd, od = 64, cfg.scene.n_def, cfg.scene.obs_dim
    obs = torch.rand(T, nd, od, generator=data)
    m.buffer.add(Batch(obs, torch.rand(T, nd, 5, generator=data),
                       torch.rand(T, nd, generator=data) * 5, obs.flip(0), torch.zeros(T, nd),
                       torch.ones(T, nd)))
    return m


def test_twin_critics_regress_both_on_the_smaller_target():
    m = _td3()
    assert m.twins is not None and len(m.critic_opt.param_groups[0]["params"]) == 2 * len(
        list(m.critics.parameters()))
    batch = m.buffer.sample(32, torch.Generator().manual_seed(5))
    with torch.no_grad():
        next_a = torch.sigmoid(m.actor_target.logits(batch.next_inputs[None])[0])
        q1, q2 = m.critic_target(batch.next_inputs, next_a), m.twin_target(batch.next_inputs, next_a)
        assert (q1 != q2).any()  # two independently initialised critics
        y = batch.rewards + m.cfg.gamma * torch.minimum(q1, q2)
        expected = sum(((c(batch.inputs, batch.actions) - y) ** 2).sum()
                       for c in (m.critics, m.twins)) / 64
    stats = m.update(torch.Generator().manual_seed(5))  # the same rows as the sample above
    assert abs(stats["critic_loss"] - float(expected)) < 1e-4 * float(expected)


def test_policy_delay_updates_the_actor_every_second_step_and_resumes():
    m = _td3("maddpg.policy_delay=2", "maddpg.target_noise=0.1")
    actor0 = m.actor.flat().clone()
    g = torch.Generator().manual_seed(3)
    first = m.update(g)
    assert first["actor_loss"] != first["actor_loss"]  # NaN: the actor skipped this step
    assert torch.equal(m.actor.flat(), actor0)
    state = copy.deepcopy(m.state_dict())  # as a checkpoint on disk: no shared tensors
    resumed = _td3("maddpg.policy_delay=2", "maddpg.target_noise=0.1")
    resumed.load_state_dict(state)
    g2 = torch.Generator().manual_seed(4)
    a, b = m.update(torch.Generator().manual_seed(4)), resumed.update(g2)
    assert a == b and a["actor_loss"] == a["actor_loss"]  # the second step moves the actor
    assert not torch.equal(m.actor.flat(), actor0)
    assert torch.equal(m.actor.flat(), resumed.actor.flat())
    for p, q in zip(m.twin_target.parameters(), resumed.twin_target.parameters()):
        torch.testing.assert_close(p, q)


def test_c51_projection_by_hand():
    # support {0, 1, 2, 3, 4}; mass 0.5 on z = 1 and 0.5 on z = 3, r = 0.5, discount 0.5:
    # Tz = 1.0 (on atom 1) and 2.0 (on atom 2); then r = 1.25: Tz = 1.75 -> 0.25 of its mass
    # on atom 1 and 0.75 on atom 2, and 2.75 -> 0.25 on 2, 0.75 on 3; r = 10: all clipped to 4
    support = torch.arange(5.0)
    p = torch.tensor([[0.0, 0.5, 0.0, 0.5, 0.0]] * 3)
    got = project(p, torch.tensor([0.5, 1.25, 10.0]), torch.tensor([0.5, 0.5, 0.5]), support)
    want = torch.tensor([[0.0, 0.5, 0.5, 0.0, 0.0],
                         [0.0, 0.125, 0.375 + 0.125, 0.375, 0.0],
                         [0.0, 0.0, 0.0, 0.0, 1.0]])
    torch.testing.assert_close(got, want)
    # a terminal row (discount 0): everything on r itself, split between its atoms
    got = project(p[:1], torch.tensor([2.5]), torch.tensor([0.0]), support)
    torch.testing.assert_close(got, torch.tensor([[0.0, 0.0, 0.5, 0.5, 0.0]]))


def test_distributional_critic_learns_a_constant_return():
    # every row: reward 2, terminal. The critics' mean value goes to 2
    cfg = build_config("smoke", overrides=["net.layers=2", "net.actor_width=8", "net.critic_width=16",
                                           "maddpg.batch_size=64", "maddpg.critic_atoms=21",
                                           "maddpg.v_min=-5", "maddpg.v_max=5",
                                           "maddpg.twin_critics=true", "maddpg.lr_critic=0.01"])
    g = torch.Generator().manual_seed(0)
    m = MADDPG(cfg.scene, cfg.net, cfg.maddpg, torch.device("cpu"), g)
    T, nd, od = 128, cfg.scene.n_def, cfg.scene.obs_dim
    obs = torch.rand(T, nd, od, generator=g)
    m.buffer.add(Batch(obs, torch.rand(T, nd, 5, generator=g), torch.full((T, nd), 2.0), obs,
                       torch.ones(T, nd), torch.ones(T, nd)))
    first = m.update(g)
    for _ in range(300):
        last = m.update(g)
    assert last["critic_loss"] < first["critic_loss"]
    assert abs(last["q_mean"] - 2.0) < 0.2
