"""MAPPO and IPPO (learners/ppo.py, learners/methods/ppo.py): GAE and the clipped loss by
hand, masking, parameter sharing, the exported team, resume, determinism, learning."""

import math

import pytest
import torch

from mrpm_cli.config import build_config
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.learners.ppo import PPO, clipped_surrogate
from mrpm_cli.learners.returns import gae
from mrpm_cli.policies.features import ObservationFeatures
from mrpm_cli.policies.networks import TeamActors
from train_runs import assert_resume_equals_one_go, assert_same, metrics, train


def test_gae_by_hand_with_a_termination_and_a_time_limit():
    """Three steps, gamma 0.9, lambda 0.5. Defender 0 terminates at step 1 (no bootstrap,
    not live at step 2); defender 1 runs to the time limit and bootstraps V(obs_3) = 10."""
    rewards = torch.tensor([[[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]])  # (1, 3, 2)
    values = torch.tensor([[[0.5, 1.0], [1.0, 2.0], [2.0, 3.0], [4.0, 10.0]]])
    terminal = torch.tensor([[[False, False], [True, False], [False, False]]])
    live = torch.tensor([[[True, True], [True, True], [False, True]]])
    adv, ret = gae(rewards, values, terminal, live, gamma=0.9, lam=0.5)
    # defender 0: A1 = 2 - 1 = 1; A0 = (1 + 0.9 - 0.5) + 0.45 * 1 = 1.85; A2 = 0
    # defender 1: A2 = 1 + 9 - 3 = 7; A1 = (1 + 2.7 - 2) + 0.45 * 7 = 4.85;
    #             A0 = (1 + 1.8 - 1) + 0.45 * 4.85 = 3.9825
    torch.testing.assert_close(adv[0], torch.tensor([[1.85, 3.9825], [1.0, 4.85], [0.0, 7.0]]))
    torch.testing.assert_close(ret[0], torch.tensor([[2.35, 4.9825], [2.0, 6.85], [0.0, 10.0]]))


def test_clipped_surrogate_by_hand():
    """Ratio 1.5 with advantage +1 is clipped to 1.2; ratio 0.5 with advantage -1 to
    -0.8 (the pessimistic side of each)."""
    logp = torch.log(torch.tensor([1.5, 0.5]))
    out = clipped_surrogate(logp, torch.zeros(2), torch.tensor([1.0, -1.0]), 0.2)
    torch.testing.assert_close(out, torch.tensor([1.2, -0.8]))
    inside = clipped_surrogate(torch.log(torch.tensor([1.1])), torch.zeros(1),
                               torch.tensor([2.0]), 0.2)
    torch.testing.assert_close(inside, torch.tensor([2.2]))  # unclipped inside the band


def _ppo(method="mappo", sets=()):
    cfg = build_config("smoke", overrides=[f"train.method={method}", *sets])
    f = ObservationFeatures.from_config(cfg.scene, cfg.net, "cpu")
    gen = torch.Generator().manual_seed(0)
    return cfg, f, PPO(cfg.scene, cfg.net, cfg.ppo, method == "mappo", f, "cpu", gen)


def _batch(cfg, f, rows=64, seed=1):
    g = torch.Generator().manual_seed(seed)
    n = cfg.scene.n_def
    r = lambda *s: torch.randn(*s, generator=g)  # noqa: E731
    return {"x": r(rows, n, f.out_dim), "u": r(rows, n, 5), "logp": r(rows, n),
            "adv": r(rows, n), "ret": r(rows, n), "value": r(rows, n),
            "mask": torch.ones(rows, n)}


@pytest.mark.parametrize("method", ["mappo", "ippo"])
def test_a_dead_defender_changes_no_gradient(method):
    """Defender 1 is dead in every row: whatever its samples, advantages and returns hold,
    the loss and every gradient are the same."""
    cfg, f, ppo = _ppo(method, ["ppo.value_clip=0.2"])
    b = _batch(cfg, f)
    b["mask"][:, 1] = 0
    grads = []
    for fill in (0.0, 1e3):
        c = dict(b)
        for k in ("u", "logp", "adv", "ret", "value"):
            c[k] = b[k].clone()
            c[k][:, 1] = fill
        loss, _ = ppo.loss(c)
        ppo.opt.zero_grad()
        loss.backward()
        grads.append([p.grad.clone() for p in ppo.params if p.grad is not None])
    for a, z in zip(*grads):
        torch.testing.assert_close(a, z)


def test_shared_actor_is_one_set_of_weights_and_separate_actors_are_not():
    _, _, shared = _ppo("mappo", ["ppo.share_actor=true"])
    _, _, separate = _ppo("mappo", ["ppo.share_actor=false"])
    assert shared.actor.mean.net.n_models == 1 and shared.actor.log_std.shape == (1, 5)
    assert separate.actor.mean.net.n_models == 2 and separate.actor.log_std.shape == (2, 5)
    assert shared.critic.value.net.n_models == 1
    n_shared = sum(p.numel() for p in shared.actor.parameters())
    n_separate = sum(p.numel() for p in separate.actor.parameters())
    assert n_shared < n_separate


@pytest.mark.parametrize("sets", [
    ["ppo.share_actor=true"], ["ppo.share_actor=false"],
    ["ppo.share_actor=true", "net.encoder=entity"], ["ppo.share_actor=false", "net.encoder=entity"],
])
def test_exported_team_plays_the_policy_mean(sets):
    """x* of a PPO run is an ordinary team: TeamActors loaded with ``team_flat`` gives
    sigmoid(mean) of the Gaussian policy, the agent index folded into each slot's bias."""
    cfg, f, ppo = _ppo("ippo", sets)
    with torch.no_grad():
        for p in ppo.actor.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=torch.Generator().manual_seed(2)))
    team = TeamActors.from_config(1, cfg.scene, cfg.net, "cpu", features=f)
    team.load_flat(ppo.actor.team_flat()[None])
    x = _batch(cfg, f, rows=32)["x"]
    if cfg.net.encoder == "entity":  # tokens need running flags of 0/1: take real inputs
        from mrpm_cli.scene import MRPE
        env = MRPE(cfg.scene, "cpu")
        _, obs = env.reset(torch.arange(32))
        x = f.inputs(obs)[0]
    with torch.no_grad():
        want = torch.sigmoid(ppo.actor.mean(x))
        got = torch.sigmoid(team.logits(x[None])[0])
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
    if cfg.ppo.share_actor:  # one shared set of weights: the slots differ only in b0
        slots = team.flat()[0].reshape(2, -1)
        assert (slots[0] != slots[1]).sum() <= cfg.net.actor_width


def test_log_prob_and_entropy_are_the_gaussians():
    cfg, f, ppo = _ppo("ippo", ["ppo.init_log_std=-0.5"])
    mean, u = torch.zeros(4, 2, 5), torch.full((4, 2, 5), 0.3)
    normal = torch.distributions.Normal(0.0, math.exp(-0.5))
    torch.testing.assert_close(ppo.actor.log_prob(mean, u),
                               normal.log_prob(torch.tensor(0.3)).repeat(4, 2) * 5)
    torch.testing.assert_close(ppo.actor.entropy(), normal.entropy().reshape(1) * 5)


def test_counts_and_rows_of_an_iteration():
    """One iteration plays ppo.episodes whole episodes; every (episode, step) with a live
    defender is one row; gradient steps are epochs times whole minibatches."""
    cfg = build_config("smoke", overrides=["train.method=mappo", "train.test_every=1"])
    trainer = Trainer(cfg, torch.device("cpu"))
    row = trainer.step()
    rows = row["env_steps"]  # every played step has a live defender
    assert row["grad_updates"] == cfg.ppo.epochs * (rows // cfg.ppo.minibatch)
    assert math.isfinite(row["test_success_rate"]) and math.isfinite(row["critic_loss"])


def test_learning_rate_anneals_over_the_budget():
    cfg = build_config("smoke", overrides=["train.method=ippo", "ppo.anneal_lr=true",
                                           "train.generations=4", "ppo.lr=0.004"])
    trainer = Trainer(cfg, torch.device("cpu"))
    assert trainer.learner.learning_rate(0, 0) == pytest.approx(0.004)
    assert trainer.learner.learning_rate(3, 0) == pytest.approx(0.001)


@pytest.mark.parametrize("method, sets", [
    ("mappo", []),
    pytest.param("ippo", ["ppo.share_actor=false", "ppo.value_clip=0.2",
                          "ppo.entropy_coef=0.01"], marks=pytest.mark.slow),
    pytest.param("ippo", ["net.encoder=entity", "ppo.target_kl=0.001"], marks=pytest.mark.slow),
])
def test_resume_equals_one_go_and_same_seed_same_run(method, sets, tmp_path, capsys):
    settings = [f"train.method={method}", *sets]
    assert_resume_equals_one_go(settings, tmp_path, capsys)
    again = tmp_path / "again"
    flags = [a for s in settings for a in ("--set", s)]
    assert train([*flags, "--generations", "4", "--out", str(again)], capsys)[0] == 0
    assert_same(metrics(tmp_path / "one"), metrics(again))


@pytest.mark.parametrize("method", ["mappo", "ippo"])
def test_ppo_learns_to_intercept(method):
    """presets/easy1v1.yaml: a single intruder. Far better than the untrained team in well
    under a minute (measured: 5 % untrained, 34 % after 16 iterations, 19-29 s)."""
    cfg = build_config("easy1v1", overrides=[f"train.method={method}", "train.generations=16",
                                             "train.test_every=16", "ppo.episodes=64",
                                             "ppo.minibatch=512", "ppo.epochs=4", "ppo.lr=0.003"])
    trainer = Trainer(cfg, torch.device("cpu"))
    untrained_sr = trainer.test()[0]
    for _ in range(cfg.train.generations):
        row = trainer.step()
    trained_sr = row["test_success_rate"]
    assert trained_sr >= 0.25 and trained_sr >= untrained_sr + 0.15, (untrained_sr, trained_sr)


def test_mappo_with_the_entity_encoder_is_refused(tmp_path, capsys):
    """No silent change of method: MAPPO has no centralised entity critic."""
    code, out, err = train(["--method", "mappo", "--set", "net.encoder=entity",
                            "--generations", "1", "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and err.count("\n") == 1 and "--method ippo" in err, err
    assert not (tmp_path / "r").exists()
    cfg, f, _ = _ppo("ippo", ["net.encoder=entity"])
    with pytest.raises(ValueError, match="MLP encoder"):  # nor can the learner be made so
        PPO(cfg.scene, cfg.net, cfg.ppo, True, f, "cpu", torch.Generator().manual_seed(0))
