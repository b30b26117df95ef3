"""Plan-level actions (``net.action: plan``, ``policies/plan.py``) and their learner,
DAgger (``learners/methods/dagger.py``): the mechanism on a hand-built state, resume
equals one go, two generations through the loop, and a held-out evaluation that never
lets ``assign`` or ``lookahead`` plan."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from mrpm_cli import rng
from mrpm_cli.cli.app import main
from mrpm_cli.config import ConfigError, build_config
from mrpm_cli.learners.methods.dagger import DAggerLearner
from mrpm_cli.learners.trainer import CORE_COLUMNS, Trainer
from mrpm_cli.policies.assign import Assign
from mrpm_cli.policies.intercept import accel_to_action
from mrpm_cli.policies.lookahead import Lookahead
from mrpm_cli.policies.plan import PlanCommands
from mrpm_cli.scene.mrpe import MRPE

PLAN = ["train.method=dagger", "net.action=plan", "net.sort_intruders=true",
        "dagger.episodes=4", "dagger.label_every=60", "dagger.updates=5",
        "dagger.batch_size=32", "dagger.dataset=60", "train.test_episodes=4"]


def _hand_state(int_running=(True, True, True)):
    """2v3, everything at rest: defenders at (100, 100) and (100, 80); intruders 0 at
    (100, 190), 1 at (170, 100), 2 at (100, 130). From either defender intruder 2 is
    nearest, then 1, then 0 (defender 1: 50, 72.8, 110)."""
    cfg = build_config("smoke", overrides=PLAN)
    env = MRPE(cfg.scene)
    state, _ = env.reset(rng.train_seeds(0, 0, 1))
    pos = torch.tensor([[[100.0, 100.0], [100.0, 80.0], [100.0, 190.0], [170.0, 100.0],
                         [100.0, 130.0]]])
    running = torch.tensor([[True, True, *int_running]])
    state = replace(state, pos=pos, vel=torch.zeros_like(pos), running=running)
    feat = env._features(pos.permute(2, 1, 0), torch.zeros_like(pos).permute(2, 1, 0),
                         running.T)  # (5N, n_def, 1), the scene's value-major layout
    obs = torch.cat([feat, feat]).permute(2, 1, 0)  # (1, n_def, 10N), both halves alike
    return cfg, state, obs


def _commands(cfg):
    from mrpm_cli.policies.features import ObservationFeatures

    features = ObservationFeatures.from_config(cfg.scene, cfg.net)
    return PlanCommands.from_config(cfg, features), features


def test_a_chosen_intruder_and_mode_fly_assigns_controller():
    cfg, state, obs = _hand_state()
    plan, features = _commands(cfg)
    # 2v3's assign holds at 40 only: modes (pursue, hold 40), classes place * 2 + mode
    assert plan.radii == (0.0, 40.0) and plan.n_classes == 6
    x = features(obs)
    logits = torch.zeros(1, 2, 6)
    logits[0, 0, 3] = 1.0  # defender 0: place 1 (intruder 1, second nearest), hold
    logits[0, 1, 0] = 1.0  # defender 1: place 0 (intruder 2, nearest), pursue
    target, mode = plan.choose(logits, x, obs)
    assert target.tolist() == [[1, 2]] and mode.tolist() == [[1, 0]]
    hold = torch.tensor([[40.0, 0.0]])
    expected = accel_to_action(plan.controller.fly(state, target, hold).accel,
                               cfg.scene.def_a_max)
    assert torch.equal(plan(state, obs, x, logits), expected)
    # the controller is the case's assign (its settings file), flying that choice alone
    assert plan.controller.hold_radii == (40.0,) and plan.controller.keep_bonus == 1.0


def test_intruders_that_are_done_are_never_chosen():
    # intruder 2 done: the places are now intruder 1, intruder 0, intruder 2 (done last)
    cfg, state, obs = _hand_state(int_running=(True, True, False))
    plan, features = _commands(cfg)
    x = features(obs)
    logits = torch.zeros(1, 2, 6)
    logits[0, :, 4] = 10.0  # place 2 (intruder 2), pursue: masked out
    logits[0, :, 3] = 5.0  # place 1 (intruder 0), hold
    target, mode = plan.choose(logits, x, obs)
    assert target.tolist() == [[0, 0]] and mode.tolist() == [[1, 1]]
    # none running: no target (assign's controller then guards)
    cfg, state, obs = _hand_state(int_running=(False, False, False))
    assert plan.choose(logits, features(obs), obs)[0].tolist() == [[-1, -1]]


def test_a_teachers_decision_becomes_the_class_of_its_place_and_mode():
    cfg, state, obs = _hand_state()
    plan, _ = _commands(cfg)
    # defender 0 pursues intruder 2 (place 0); defender 1 holds on intruder 0 (place 2) at
    # 55, whose nearest mode is the hold at 40
    target, hold = torch.tensor([[2, 0]]), torch.tensor([[0.0, 55.0]])
    assert plan.classes(target, hold, obs).tolist() == [[0 * 2 + 0, 2 * 2 + 1]]
    assert plan.classes(torch.tensor([[-1, 1]]), torch.tensor([[0.0, 40.0]]), obs).tolist() \
        == [[-1, 1 * 2 + 1]]
    # without sorting, the places are the scene's indices
    unsorted = build_config("smoke", overrides=PLAN + ["net.sort_intruders=false"])
    plain, _ = _commands(unsorted)
    assert plain.classes(target, hold, obs).tolist() == [[2 * 2 + 0, 0 * 2 + 1]]


def test_held_decisions_last_decision_every_steps():
    cfg, state, obs = _hand_state()
    plan, features = _commands(replace(cfg, net=replace(cfg.net, decision_every=3)))
    x = features(obs)
    first, second = torch.zeros(1, 2, 6), torch.zeros(1, 2, 6)
    first[..., 0], second[..., 3] = 1.0, 1.0
    a0 = plan(state, obs, x, first)  # step 0: chosen
    held = plan(replace(state, step=1), obs, x, second)  # step 1: the step-0 choice held
    assert torch.equal(held, plan.fly(replace(state, step=1), torch.tensor([[2, 2]]),
                                      torch.zeros(1, 2, dtype=torch.long)))
    assert torch.equal(a0, held)
    plan(replace(state, step=2), obs, x, second)
    fresh = plan(replace(state, step=3), obs, x, second)  # step 3: chosen again
    assert torch.equal(fresh, plan.fly(replace(state, step=3), torch.tensor([[1, 1]]),
                                       torch.ones(1, 2, dtype=torch.long)))


def test_plan_actions_need_the_dagger_method():
    with pytest.raises(ConfigError, match="dagger"):
        build_config("smoke", overrides=["net.action=plan"])
    with pytest.raises(ConfigError, match="dagger"):
        build_config("smoke", overrides=["train.method=dagger"])
    with pytest.raises(ConfigError, match="teacher"):
        build_config("smoke", overrides=PLAN + ["dagger.teacher=greedy"])


def _same(a: dict, b: dict) -> bool:
    keys = set(a) - {"wall_time"}
    return all(torch.equal(torch.as_tensor(a[k]), torch.as_tensor(b[k])) or
               (a[k] != a[k] and b[k] != b[k]) for k in keys)


MATE_TIMES = ["net.encoder=entity", "net.intercept_inputs=true", "net.mate_times=true"]


@pytest.mark.parametrize("net", [["net.encoder=mlp"], ["net.encoder=entity"], MATE_TIMES],
                         ids=["mlp", "entity", "mate_times"])
def test_dagger_trains_two_generations_and_resumes_as_one_go(net):
    cfg = build_config("smoke", overrides=PLAN + ["dagger.teacher=assign", "train.test_every=2",
                                                  "dagger.dataset=40", *net])
    trainer = Trainer(cfg, torch.device("cpu"))
    first = trainer.step()
    state = trainer.state_dict()
    second = trainer.step()
    assert set(first) == set(second) == set(CORE_COLUMNS) | set(DAggerLearner.columns)
    assert first["beta"] == 0.5 and second["beta"] == 0.25
    assert first["labels"] > 0 and second["grad_updates"] == 10
    # the dataset is a ring of the newest 40 labelled states
    assert second["dataset"] == min(40, first["labels"] + second["labels"])
    assert 0 < second["loss"] < 10 and second["test_success_rate"] >= 0
    resumed = Trainer(cfg, torch.device("cpu"))
    resumed.load_state_dict(state)
    again = resumed.step()
    assert _same(again, second)
    for key in ("dagger_x", "dagger_y"):
        assert torch.equal(resumed.state_dict()[key], trainer.state_dict()[key])
    assert torch.equal(resumed.best_team(), trainer.best_team())


def test_lookahead_labels_the_students_states():
    cfg = build_config("smoke", overrides=PLAN + ["dagger.label_every=150", "dagger.updates=2"])
    row = Trainer(cfg, torch.device("cpu")).step()
    assert 0 <= row["teacher_wins"] <= 1 and row["labels"] > 0


def test_evaluating_a_plan_team_never_lets_assign_or_lookahead_plan(tmp_path, monkeypatch, capsys):
    run = tmp_path / "run"
    args = ["train", "--preset", "smoke", "-g", "2", "-q", "--threads", "1", "--out", str(run)]
    for s in PLAN + ["dagger.teacher=assign", "train.checkpoint_every=2"]:
        args += ["--set", s]
    assert main(args) == 0

    def refuse(*args, **kwargs):
        raise AssertionError("the planner ran in a held-out evaluation")

    for cls, name in ((Assign, "_plan"), (Assign, "decide"), (Lookahead, "_plan"),
                      (Lookahead, "label"), (Lookahead, "__call__"), (Assign, "__call__")):
        monkeypatch.setattr(cls, name, refuse)
    out = tmp_path / "eval"
    assert main(["evaluate", str(run), "-n", "64", "-q", "--out", str(out)]) == 0
    assert (out / "eval.h5").is_file()
    # an export holds the actors alone, not the controller: refused in one line
    target = tmp_path / "team.pt"
    capsys.readouterr()
    assert main(["export", str(run), "--format", "torchscript", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert "plan-level" in err and err.count("\n") == 1 and not target.exists()


def test_lookahead_modes_are_the_distinct_controllers_of_its_variants():
    """2v3's lookahead (presets/scripted/2v3.yaml): variants 0 and 4 differ only in their
    planning, so they share a controller, holding at 25, 40 and 55; variants 1 and 2 hold
    at none; variant 3 holds at 30 and 50. Modes: c0 pursue/25/40/55, c1 pursue, c2
    pursue, c3 pursue/30/50 -> 9 modes, 27 classes."""
    cfg, state, obs = _hand_state()
    cfg = replace(cfg, net=replace(cfg.net, plan_modes="lookahead"))
    plan, features = _commands(cfg)
    assert plan.modes == [(0, 0.0), (0, 25.0), (0, 40.0), (0, 55.0), (1, 0.0), (2, 0.0),
                          (3, 0.0), (3, 30.0), (3, 50.0)]
    assert plan.variant_controller == (0, 1, 2, 3, 0) and plan.n_classes == 27
    c3 = plan.controllers[3]
    assert (c3.approach_speeds[0], c3.avoid_dist, c3.near_dist, c3.idle) == (9.0, 4.0, 15.0,
                                                                             "chase")
    # variant 3: defender 0 pursues intruder 2 (place 0) -> mode 6; defender 1 holds on
    # intruder 0 (place 2) at 55 -> c3's nearest, 50 -> mode 8
    target, hold = torch.tensor([[2, 0]]), torch.tensor([[0.0, 55.0]])
    assert plan.classes(target, hold, obs, torch.tensor([3])).tolist() == [[6, 2 * 9 + 8]]
    # variant 1 holds at none: pursue (mode 4); variant 4's hold at 25 is c0's (mode 1)
    assert plan.classes(target, hold, obs, torch.tensor([1])).tolist() == [[4, 2 * 9 + 4]]
    hold25 = torch.tensor([[25.0, 25.0]])
    assert plan.classes(target, hold25, obs, torch.tensor([4])).tolist() == [[1, 2 * 9 + 1]]
    # each defender flown by its own mode's controller (on 8 episodes' first states)
    state, _ = MRPE(cfg.scene).reset(rng.train_seeds(0, 0, 8))
    target, mode = torch.tensor([[2, 0]]).expand(8, 2), torch.tensor([[6, 1]]).expand(8, 2)
    a = plan.fly(state, target, mode)
    radius = torch.tensor([[0.0, 25.0]]).expand(8, 2)  # each controller flies both
    own3 = accel_to_action(c3.fly(state, target, radius).accel, cfg.scene.def_a_max)
    own0 = accel_to_action(plan.controllers[0].fly(state, target, radius).accel,
                           cfg.scene.def_a_max)
    assert torch.equal(a[:, 0], own3[:, 0]) and torch.equal(a[:, 1], own0[:, 1])
    assert not torch.equal(own3[:, 1], own0[:, 1])  # the rows came from different flights


def test_the_entity_plan_head_scores_each_intruder_from_its_own_token():
    """Without sorting, the intruders' places are their scene indices: swapping two
    intruders in the observation swaps their blocks of logits (each block the scorer's
    output for that intruder's token and the shared context), and a team of one network
    scores the intruders of any case (2v3: 3 blocks, 3v5: 5, same parameters)."""
    from mrpm_cli.policies.features import ObservationFeatures
    from mrpm_cli.policies.networks import TeamActors

    over = PLAN + ["net.encoder=entity", "net.sort_intruders=false"]
    cfg = build_config("smoke", overrides=over)
    features = ObservationFeatures.from_config(cfg.scene, cfg.net)
    plan = PlanCommands.from_config(cfg, features)
    actors = TeamActors.from_config(1, cfg.scene, cfg.net, features=features, plan=plan,
                                    generator=torch.Generator().manual_seed(0))
    state, obs = MRPE(cfg.scene).reset(rng.train_seeds(0, 0, 4))
    logits = actors.logits(features(obs)[None])[0]  # (4, n_def, 3 * n_modes)
    assert logits.shape == (4, 2, 3 * plan.n_modes)
    # swap intruders 0 and 2 in both halves of every defender's observation
    n_agents, block = cfg.scene.n_def + cfg.scene.n_int, obs.shape[-1] // (2 * (2 + 3))
    view = obs.unflatten(-1, (2, n_agents, block)).clone()
    view[..., [2, 4], :] = view[..., [4, 2], :]
    swapped = actors.logits(features(view.flatten(-3))[None])[0].unflatten(-1, (3, -1))
    blocks = logits.unflatten(-1, (3, -1))
    torch.testing.assert_close(swapped[..., [2, 1, 0], :], blocks)
    big = build_config("smoke", case="3v5", overrides=over)
    big_features = ObservationFeatures.from_config(big.scene, big.net)
    other = TeamActors.from_config(1, big.scene, big.net, features=big_features,
                                   plan=PlanCommands(plan.controllers, big_features))
    assert other.agent_dim == actors.agent_dim  # one network per defender, any team size
    assert other.logits(big_features(MRPE(big.scene).reset(rng.train_seeds(0, 0, 4))[1])[None]
                        ).shape == (1, 4, 3, 5 * plan.n_modes)


def test_an_entity_plan_team_plays_other_cases_with_its_own_controllers(tmp_path, capsys):
    """Trained on 2v3 (smoke), played on 3v5 and on 4v7 (where assign cannot enumerate its
    plans): the modes are still 2v3's, flown by controller-only assigns."""
    from mrpm_cli.runs.training import best_team_actors

    run = tmp_path / "run"
    args = ["train", "--preset", "smoke", "-g", "2", "-q", "--threads", "1", "--out", str(run)]
    for s in PLAN + ["dagger.teacher=assign", "train.checkpoint_every=2", "net.encoder=entity",
                     "net.plan_modes=lookahead"]:
        args += ["--set", s]
    assert main(args) == 0
    _, trained = best_team_actors(run, torch.device("cpu"))
    cfg, other = best_team_actors(run, torch.device("cpu"), case="4v7")
    assert other.plan.modes == trained.plan.modes and len(trained.plan.modes) == 9
    assert all(c.controller_only for c in other.plan.controllers)
    assert cfg.scene.case == "4v7"
    capsys.readouterr()
    assert main(["evaluate", str(run), "--case", "4v7", "-n", "8", "-q", "--out",
                 str(tmp_path / "e")]) == 0
    with pytest.raises(ValueError, match="controller-only"):
        other.plan.controller.decide(MRPE(cfg.scene).reset(rng.train_seeds(0, 0, 2))[0])


def test_run_folders_from_before_the_removed_dagger_options_still_load():
    """dagger.student_first and dagger.labels were removed (docs/journal.md): a run saved
    with their off values loads, one with them on is refused in one line."""
    from mrpm_cli.config import from_dict, without_retired

    data = build_config("smoke", overrides=PLAN).to_dict()
    data["dagger"].update(student_first=False, labels="first")
    assert from_dict(without_retired(data)) == build_config("smoke", overrides=PLAN)
    data["dagger"]["labels"] = "winners"
    with pytest.raises(ConfigError, match="dagger.labels"):
        without_retired(data)
