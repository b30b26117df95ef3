"""MADDPG updates and the transitions the trainer feeds it."""

import copy

import torch

from mrpm_cli.config import build_config
from mrpm_cli.learners.maddpg import MADDPG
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
    m.buffer.add(obs, torch.rand(T, nd, 5, generator=data), rewards, obs,
                 torch.full((T, nd), done), mask)
    return m


def test_dead_defenders_rows_do_not_change_the_update():
    a, b = _filled(0.0), _filled(1e6)
    la, lb = a.update(torch.Generator().manual_seed(2)), b.update(torch.Generator().manual_seed(2))
    assert la == lb
    for p, q in zip(a.critics.parameters(), b.critics.parameters()):
        torch.testing.assert_close(p, q)


def test_termination_cuts_the_bootstrap():
    m = _filled(0.0, done=1.0)
    batch = m.buffer.sample(16, torch.Generator().manual_seed(0))
    with torch.no_grad():
        next_a = m.actor_target.forward_team(batch.next_obs, 0)
        y = batch.rewards + CFG.maddpg.gamma * (1 - batch.done) * m.critic_target(batch.next_obs, next_a)
    torch.testing.assert_close(y, batch.rewards)


def test_trainer_stores_every_live_step_with_its_final_reward():
    cfg = build_config("smoke", overrides=["train.method=maddpg",
                                           "maddpg.episodes_per_generation=3"])
    trainer = Trainer(cfg, torch.device("cpu"))
    seen = {}

    def spy(res, priors):
        seen["res"] = res
        Trainer._store_transitions(trainer, res, priors)

    trainer._store_transitions = spy
    trainer.step()
    res, buf = seen["res"], trainer.pg.buffer
    live = res.terms.mask.any(-1)
    assert len(buf) == int(live.sum())
    reward = variant_reward(res.terms, cfg.reward.variant)[live]
    torch.testing.assert_close(buf.rewards[: len(buf)], reward)
    torch.testing.assert_close(buf.mask[: len(buf)], res.terms.mask[live].float())
    # the next observation of a stored step is the observation after it
    torch.testing.assert_close(buf.next_obs[0], res.record.obs[0, 1])
    # a time-limit cut is not a termination: no row ends unless a defender died or all
    # intruders were done
    assert int(buf.done[: len(buf)].sum()) == int(res.record.terminal[live].sum())


def test_n_step_rows_bootstrap_with_gamma_to_the_m():
    m = _filled(0.0)
    m.buffer.horizon[: len(m.buffer)] = 3.0
    batch = m.buffer.sample(CFG.maddpg.batch_size, torch.Generator().manual_seed(5))
    with torch.no_grad():
        next_a = m.actor_target.forward_team(batch.next_obs, 0)
        y = batch.rewards + CFG.maddpg.gamma ** 3 * (1 - batch.done) * m.critic_target(
            batch.next_obs, next_a)
        q = m.critics(batch.obs, batch.actions)
        want = (batch.mask * (q - y) ** 2).sum() / batch.mask.sum()
    got = m.update(torch.Generator().manual_seed(5))["critic_loss"]
    assert abs(got - float(want)) < 1e-5 * max(1.0, float(want))


def test_prepared_chunks_give_the_same_steps_as_one_by_one(monkeypatch):
    # samples drawn and featurised several steps at a time: the same losses and weights as
    # one draw and one feature pass per step (ego frame on, chunk boundaries crossed)
    import mrpm_cli.learners.maddpg as maddpg_module
    cfg = build_config("smoke", overrides=["net.layers=2", "net.actor_width=8",
                                           "net.critic_width=8", "maddpg.batch_size=16",
                                           "net.ego_frame=true", "net.sort_intruders=true",
                                           "net.polar_inputs=true"])
    runs = []
    for chunk in (1, 3):
        monkeypatch.setattr(maddpg_module, "PREPARE_CHUNK", chunk)
        trainer = Trainer(cfg, torch.device("cpu"))
        trainer.step()  # fills the buffer
        g = torch.Generator().manual_seed(7)
        runs.append((trainer.pg.updates(7, g), [p.clone() for p in trainer.pg.critics.parameters()]))
    assert runs[0][0] == runs[1][0]
    assert all(torch.equal(p, q) for p, q in zip(runs[0][1], runs[1][1]))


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
    m.buffer.add(obs, torch.rand(T, nd, 5, generator=data), torch.rand(T, nd, generator=data),
                 obs.flip(0), torch.zeros(T, nd), torch.ones(T, nd))
    return m


def test_twin_critics_regress_both_on_the_smaller_target():
    m = _td3()
    assert m.twins is not None and len(m.critic_opt.param_groups[0]["params"]) == 2 * len(
        list(m.critics.parameters()))
    batch = m.buffer.sample(32, torch.Generator().manual_seed(5))
    with torch.no_grad():
        next_a = m.actor_target.forward_team(batch.next_obs, 0)
        q1, q2 = m.critic_target(batch.next_obs, next_a), m.twin_target(batch.next_obs, next_a)
        assert (q1 != q2).any()  # two independently initialised critics
        y = batch.rewards + m.cfg.gamma * torch.minimum(q1, q2)
        expected = sum(((c(batch.obs, batch.actions) - y) ** 2).sum() for c in (m.critics, m.twins)) / 64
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
