"""Plan-level actors trained by MAPPO/IPPO (``learners/ppo.py``'s ``PlanActor``,
``learners/methods/ppo.py``): the categorical head by hand, a start from another run's x*
(``ppo.init_from``), the critics' warm-up with the actors frozen, the decaying
behaviour-cloning term, resume equals one go, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mrpm_cli.config import ConfigError, build_config
from mrpm_cli.learners.ppo import PlanActor
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.policies.features import ObservationFeatures
from mrpm_cli.policies.plan import PlanCommands
from train_runs import assert_resume_equals_one_go, train

PLAN = ["net.action=plan", "net.sort_intruders=true", "ppo.share_actor=false",
        "ppo.episodes=8", "ppo.minibatch=64", "train.test_episodes=4"]
DAGGER = ["train.method=dagger", "net.action=plan", "net.sort_intruders=true",
          "dagger.episodes=4", "dagger.label_every=60", "dagger.updates=5",
          "dagger.teacher=assign", "train.test_episodes=4"]


def _actor(cfg):
    f = ObservationFeatures.from_config(cfg.scene, cfg.net, "cpu")
    plan = PlanCommands.from_config(cfg, f)
    return PlanActor(cfg.scene, cfg.net, f, plan, "cpu", torch.Generator().manual_seed(0))


def test_the_categorical_head_by_hand():
    """Logits (0, ln 3, masked): p = (1/4, 3/4, 0), so log pi(1) = ln 3/4 and the entropy
    is -(1/4 ln 1/4 + 3/4 ln 3/4) = 0.5623; the masked class adds nothing and is never
    drawn, and every gradient stays finite."""
    cfg = build_config("smoke", overrides=["train.method=ippo", *PLAN])
    actor = _actor(cfg)
    logits = torch.tensor([[[0.0, math.log(3.0), PlanActor.MASKED]]], requires_grad=True)
    lp = actor.log_prob(logits, torch.tensor([[1]]))
    torch.testing.assert_close(lp, torch.tensor([[math.log(0.75)]]))
    h = actor.entropies(logits)
    torch.testing.assert_close(h, torch.tensor([[-(0.25 * math.log(0.25) + 0.75 * math.log(0.75))]]))
    (h.sum() + lp.sum()).backward()
    assert torch.isfinite(logits.grad).all() and logits.grad[0, 0, 2] == 0


def test_samples_never_choose_an_intruder_that_is_done_and_follow_the_softmax():
    """test_plan's hand-built 2v3 state with intruder 1 done, drawn 4,000 times."""
    from test_plan import _hand_state

    cfg = build_config("smoke", overrides=["train.method=ippo", *PLAN])
    actor = _actor(cfg)
    _, _, obs = _hand_state(int_running=(True, False, True))
    x = actor.team.features(obs).expand(4000, -1, -1)
    logits = actor.mean(x)
    k = actor.sample(x, torch.Generator().manual_seed(1))
    open_ = logits > PlanActor.MASKED
    assert open_.gather(-1, k[..., None]).all() and not open_.all()
    freq = torch.bincount(k[:, 0], minlength=logits.shape[-1]).float() / x.shape[0]
    torch.testing.assert_close(freq, torch.softmax(logits[0, 0], -1), atol=0.03, rtol=0)


@pytest.mark.parametrize("method,sets", [
    ("mappo", []), ("ippo", ["net.encoder=entity"]),
    ("ippo", ["net.encoder=entity", "net.intercept_inputs=true", "net.mate_times=true"])])
def test_plan_ppo_resumes_as_one_go(method, sets, tmp_path, capsys):
    assert_resume_equals_one_go([f"train.method={method}", *PLAN, *sets], tmp_path, capsys)


def test_a_start_from_a_dagger_run_warms_the_critics_then_clones_the_start(tmp_path, capsys):
    """x* of a DAgger run starts the actors exactly; in the warm-up iteration the actors
    do not move and the cloning term (the cross-entropy of the start's choices under the
    actors, which are the start) equals the policy's entropy; after it they move, and the
    term's weight decays by bc_decay per iteration."""
    start = tmp_path / "dagger"
    code, _, err = train([*[a for s in DAGGER for a in ("--set", s)], "-g", "2", "--out", str(start)],
                         capsys)
    assert code == 0, err
    cfg = build_config("smoke", overrides=["train.method=ippo", *PLAN, f"ppo.init_from={start}",
                                           "ppo.critic_warmup=1", "ppo.bc_coef=2.0",
                                           "ppo.bc_decay=0.5"])
    trainer = Trainer(cfg, torch.device("cpu"))
    x_star = torch.load(start / "best_team.pt")["team"].flatten()
    assert torch.equal(trainer.learner.ppo.actor.team_flat(), x_star)
    first = trainer.step()
    assert first["actor_frozen"] == 1.0 and first["bc_weight"] == 2.0
    assert torch.equal(trainer.learner.ppo.actor.team_flat(), x_star)
    assert first["bc_loss"] == pytest.approx(first["entropy"], rel=1e-6)
    weights = []
    for _ in range(2):
        row = trainer.step()
        assert row["actor_frozen"] == 0.0
        weights.append(row["bc_weight"])
    assert weights == [2.0, 1.0]
    assert not torch.equal(trainer.learner.ppo.actor.team_flat(), x_star)
    assert torch.equal(trainer.learner.start.team.flat()[0], x_star)  # the start stays


def test_a_start_with_other_network_settings_is_refused_in_one_line(tmp_path, capsys):
    start = tmp_path / "dagger"
    assert train([*[a for s in DAGGER for a in ("--set", s)], "-g", "1", "--out", str(start)],
                 capsys)[0] == 0
    sets = ["train.method=ippo", *PLAN, f"ppo.init_from={start}", "net.actor_width=32"]
    code, _, err = train([*[a for s in sets for a in ("--set", s)], "-g", "1",
                          "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and err.count("\n") == 1 and "net.actor_width" in err, err
    assert not (tmp_path / "r").exists()
    missing = ["train.method=ippo", *PLAN, f"ppo.init_from={tmp_path / 'nothing'}"]
    code, _, err = train([*[a for s in missing for a in ("--set", s)], "-g", "1",
                          "--out", str(tmp_path / "r2")], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert not (tmp_path / "r2").exists()


@pytest.mark.parametrize("sets,words", [
    (["train.method=mrpm", "net.action=plan"], "dagger, mappo or ippo"),
    (["train.method=ippo", "net.action=plan"], "share_actor=false"),
    (["train.method=ippo", *PLAN, "net.decision_every=5"], "decision_every=1"),
    (["train.method=ippo", *PLAN, "ppo.bc_coef=1"], "set ppo.init_from"),
    (["train.method=ippo", "ppo.init_from=runs/x"], "plan-level PPO actors"),
    (["train.method=ippo", *PLAN, "ppo.bc_decay=0"], "bc_decay"),
])
def test_settings_plan_ppo_cannot_train_are_refused(sets, words):
    with pytest.raises(ConfigError, match=words):
        build_config("smoke", overrides=sets)


def test_the_success_reward_is_one_at_each_defenders_last_step_of_a_won_episode():
    """Episode 0 won: 1 at defender 0's last live step (3) and defender 1's (2); episode
    1 lost: all zeros."""
    from types import SimpleNamespace

    from mrpm_cli.learners.methods.ppo import PPOLearner

    cfg = build_config("smoke", overrides=["train.method=ippo", "ppo.reward=success"])
    learner = PPOLearner.__new__(PPOLearner)
    learner.cfg = cfg
    live = torch.tensor([[[1, 1], [1, 1], [1, 1], [1, 0]],
                         [[1, 1], [1, 1], [0, 0], [0, 0]]], dtype=torch.bool)
    played = SimpleNamespace(results=SimpleNamespace(
        terms=SimpleNamespace(usual=torch.zeros(2, 4, 2)), success=torch.tensor([True, False])))
    r = learner._rewards(played, live)
    expected = torch.zeros(2, 4, 2)
    expected[0, 3, 0] = expected[0, 2, 1] = 1.0
    assert torch.equal(r, expected)
    with pytest.raises(ConfigError, match="ppo.reward"):
        build_config("smoke", overrides=["train.method=ippo", "ppo.reward=wins"])


def test_the_plan_ppo_preset_trains_its_dagger_start_first_and_is_the_recipe_measured():
    """Run J's recipe: 2v3-plan's DAgger run for 33 minutes, then MAPPO, 120 in all."""
    from mrpm_cli.config import start_config

    cfg = build_config("2v3-plan-ppo")
    assert (cfg.train.method, cfg.net.action, cfg.ppo.reward, cfg.ppo.bc_coef, cfg.ppo.bc_decay,
            cfg.ppo.critic_warmup, cfg.train.max_minutes) == ("mappo", "plan", "success", 0.3,
                                                              1.0, 8, 120.0)
    start = start_config(build_config("2v3-plan-ppo", overrides=["train.seed=2"]))
    assert start == build_config("2v3-plan", overrides=["train.seed=2", "train.max_minutes=33"])
    assert cfg.net == start.net  # the DAgger preset's networks: the start fits



def _start_preset(tmp_path):
    """A 2-generation DAgger smoke preset file, for ``ppo.init_from preset:FILE``."""
    from mrpm_cli.config import to_yaml

    path = tmp_path / "start.yaml"
    path.write_text(to_yaml(build_config("smoke", overrides=[
        *DAGGER, "train.generations=2", "train.checkpoint_every=1", "train.keep_checkpoints=2"])))
    return path


def _sets(settings):
    return [a for s in settings for a in ("--set", s)]


def test_a_start_from_a_preset_is_trained_first_in_the_run_and_counted_in_it(tmp_path, capsys):
    """``preset:FILE`` trains FILE's run with the run's seed in RUN/start, as ``mrpm train
    --preset FILE --seed 3`` does apart; the run is then the run started from that one
    (``ppo.init_from DIR``), its env steps and updates counted on from the start's. The
    curves read the start's rows first, and a sweep's figures do not take the start for a
    run of its own."""
    from mrpm_cli.figures import _read_metrics, find_runs
    from mrpm_cli.runs.teams import load_run_config
    from train_runs import assert_same, metrics

    path = _start_preset(tmp_path)
    chained, apart, after = tmp_path / "chained", tmp_path / "apart", tmp_path / "after"
    run = ["train.method=ippo", *PLAN, "ppo.critic_warmup=1", "train.seed=3"]
    code, _, err = train([*_sets(run), "--set", f"ppo.init_from=preset:{path}", "-g", "2",
                          "--out", str(chained)], capsys)
    assert code == 0, err
    assert load_run_config(chained).ppo.init_from == f"preset:{path}"
    code, _, err = train(["--preset", str(path), "--seed", "3", "--out", str(apart)], capsys)
    assert code == 0, err
    assert_same(metrics(chained / "start"), metrics(apart))
    code, _, err = train([*_sets(run), "--set", f"ppo.init_from={apart}", "-g", "2",
                          "--out", str(after)], capsys)
    assert code == 0, err
    ours, theirs, start = metrics(chained), metrics(after), metrics(apart)
    for counter in ("env_steps", "grad_updates"):
        np.testing.assert_array_equal(ours.pop(counter) - start[counter][-1], theirs.pop(counter))
    assert_same(ours, theirs)
    cols, _ = _read_metrics(chained)
    assert list(cols["generation"]) == [0, 1, 2, 3]
    np.testing.assert_array_equal(cols["env_steps"][2:] - cols["env_steps"][1],
                                  theirs_env := metrics(after)["env_steps"])
    assert theirs_env[0] > 0
    assert find_runs([tmp_path]) == sorted([chained, apart, after])


def test_a_run_stopped_in_its_start_resumes_as_one_go(tmp_path, capsys):
    """The run was killed in its start's second generation, after the first's checkpoint
    (its records written, no checkpoint of its own): --resume trains the start on from
    that checkpoint, with the start's own config, then the run, to the metrics of one go;
    a preset edited since does not change the start."""
    from mrpm_cli.runs.checkpoint import list_checkpoints
    from mrpm_cli.runs.folder import write_records
    from train_runs import assert_same, metrics, train_resume

    path = _start_preset(tmp_path)
    sets = ["train.method=ippo", *PLAN, f"ppo.init_from=preset:{path}", "train.seed=3"]
    one, two = tmp_path / "one", tmp_path / "two"
    assert train([*_sets(sets), "-g", "2", "--out", str(one)], capsys)[0] == 0
    assert train(["--preset", str(path), "--seed", "3", "--out", str(two / "start")],
                 capsys)[0] == 0
    list_checkpoints(two / "start")[-1].unlink()  # killed before generation 2's checkpoint
    write_records(two, build_config("smoke", overrides=[*sets, "train.generations=2"]), kind="train")
    path.write_text(path.read_text().replace("updates: 5", "updates: 6"))
    code, _, err = train_resume(two, 2, capsys)
    assert code == 0, err
    assert_same(metrics(one / "start"), metrics(two / "start"))
    assert_same(metrics(one), metrics(two))


def test_a_start_preset_that_cannot_start_the_run_is_refused(tmp_path):
    sets = ["train.method=ippo", *PLAN]
    with pytest.raises(ConfigError, match="no-such-preset"):
        build_config("smoke", overrides=[*sets, "ppo.init_from=preset:no-such-preset"])
    with pytest.raises(ConfigError, match="plays 2v3 with net.action accel"):
        build_config("smoke", overrides=[*sets, "ppo.init_from=preset:2v3"])
    with pytest.raises(ConfigError, match="ppo.init_minutes"):
        build_config("smoke", overrides=[*sets, f"ppo.init_from={tmp_path}", "ppo.init_minutes=5"])
    start = build_config("smoke", overrides=[*sets, f"ppo.init_from=preset:{_start_preset(tmp_path)}",
                                             "ppo.init_minutes=5"])
    from mrpm_cli.config import start_config

    assert start_config(start).train.max_minutes == 5 and start_config(start).train.method == "dagger"
