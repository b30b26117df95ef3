"""train.curriculum (learners/curriculum.py): the move-on rule by hand, stage switches in
the loop, every learner across a change of stage, resume across one, bad entries."""

import math

import numpy as np
import pytest
import torch
import yaml

from mrpm_cli.cli.app import main
from mrpm_cli.config import ConfigError, StageConfig, build_config
from mrpm_cli.learners.curriculum import moves_on, slot_index, take_slots
from mrpm_cli.learners.trainer import Trainer
from mrpm_cli.policies.networks import TeamActors, resize_teams
from test_learners import RandomWalk
from train_runs import assert_same, metrics, train, train_resume

# the smoke preset on the entity encoder (small embeddings), 2v3 as the run's case, in
# episodes of at most 60 steps (fast)
ENTITY = ["net.encoder=entity", "net.embed_width=8", "net.ego_frame=true",
          "net.polar_inputs=true", "net.intercept_inputs=true", "scene.horizon=6"]


def curriculum(*stages: str) -> str:
    return "train.curriculum=[" + ", ".join(stages) + "]"


def test_the_move_on_rule_by_hand():
    stage = StageConfig("1v2", success_rate=0.8, max_env_steps=1000)
    # (env steps the stage has played, this generation's test SR; NaN: no test) -> moves on
    worked = [(300, math.nan, False), (600, 0.79, False), (700, 0.8, True),
              (999, math.nan, False), (1000, math.nan, True), (1000, 0.1, True)]
    for steps, sr, expected in worked:
        assert moves_on(stage, False, steps, sr) is expected, (steps, sr)
        assert moves_on(stage, True, steps, sr) is False  # the last stage never ends
    assert moves_on(StageConfig("1v1", max_env_steps=5), False, 4, 1.0) is False  # no threshold
    assert moves_on(StageConfig("1v1", success_rate=0.5), False, 10 ** 12, 0.4) is False  # no cap


def test_slots_by_hand():
    assert slot_index(2, 3).tolist() == [0, 1, 0]
    assert slot_index(1, 2, groups=3).tolist() == [0, 0, 1, 1, 2, 2]
    t = torch.arange(12.0).reshape(2, 6)  # one-hot rows 2..3 of a first layer, say
    assert take_slots(t, slot_index(2, 3), axis=1, offset=2, size=2).tolist() == [
        [0, 1, 2, 3, 2, 4, 5], [6, 7, 8, 9, 8, 10, 11]]
    teams = torch.tensor([[1.0, 2, 3, 4], [5, 6, 7, 8]])  # 2 teams of 2 actors of 2 values
    assert resize_teams(teams, 2, 3).tolist() == [[1, 2, 3, 4, 1, 2], [5, 6, 7, 8, 5, 6]]


class Walker(RandomWalk):
    """test_learners' toy learner, whose stage change resizes its team."""

    columns = {"walk_step": RandomWalk.columns["walk_step"]}
    fresh_episodes = 2

    def learn(self, played):
        row, steps = super().learn(played)
        return {"walk_step": row["walk_step"]}, steps

    def next_stage(self, cfg, features):
        team = resize_teams(self.actors.flat(), self.actors.n_def, cfg.scene.n_def)
        self.actors = TeamActors.from_config(1, cfg.scene, cfg.net, features=features)
        self.actors.load_flat(team)


def test_stage_switches_in_the_loop_by_hand(monkeypatch):
    """Tests every generation with the test SRs below. Stage 0 (1v1) ends at the first
    SR >= 0.5 (generation 1); stage 1 (1v2) has no threshold and a cap of one env step,
    so it ends after its first generation (2) whatever its SR; stage 2 (2v3) is the last
    and stays, even at SR 1."""
    srs = iter([0.2, 0.5, 0.0, 0.9, 1.0, 1.0])
    real = Trainer.test
    monkeypatch.setattr(Trainer, "test", lambda self: (next(srs),) + real(self)[1:])
    cfg = build_config("smoke", overrides=ENTITY + [
        "train.test_every=1", "train.test_episodes=2", curriculum(
            "{case: 1v1, success_rate: 0.5, max_env_steps: 1000000000}",
            "{case: 1v2, max_env_steps: 1}", "{case: 2v3}")])
    trainer = Trainer(cfg, torch.device("cpu"), make_learner=Walker)
    rows, cases = [], []
    for _ in range(6):
        rows.append(trainer.step())
        cases.append(trainer.stage_cfg.scene.case)
        assert trainer.learner.candidates().shape == (1, trainer.learner.actors.dim)
    assert [r["stage"] for r in rows] == [0, 0, 1, 2, 2, 2]
    assert cases == ["1v1", "1v2", "2v3", "2v3", "2v3", "2v3"]  # the case after each
    assert trainer.stage_start == rows[2]["env_steps"]  # stage 2 began after generation 2
    assert rows[2]["env_steps"] - rows[1]["env_steps"] >= 1
    # x* starts again with each stage: after generation 1 it is the new stage's first test's
    assert rows[2]["best_test_fitness"] == rows[2]["test_fitness"]
    assert trainer.learner.actors.n_def == 2


@pytest.mark.parametrize("method", ["mrpm", "ippo"] + [  # the others' parts are in mrpm's
    pytest.param(m, marks=pytest.mark.slow) for m in ("mrpm-we", "maddpg", "de")])
def test_every_learner_runs_two_generations_per_stage(method, monkeypatch):
    """1v2 -> 2v3, the first stage ending at its first test (every 2nd generation, its SR
    set to 1): the learner carried over to two defenders, tests of the new case's
    candidates, per-slot metrics padded for the smaller team, and a run resumed from a
    checkpoint before the change equals the run in one go. (MAPPO is refused with the
    entity encoder: test_bad_curricula_are_one_line_and_exit_2.)"""
    real = Trainer.test
    monkeypatch.setattr(Trainer, "test", lambda self: (1.0,) + real(self)[1:])
    cfg = build_config("smoke", overrides=ENTITY + [
        f"train.method={method}", "train.test_every=2", "train.test_episodes=2",
        curriculum("{case: 1v2, success_rate: 0.5}", "{case: 2v3}")])
    trainer = Trainer(cfg, torch.device("cpu"))
    rows = [trainer.step()]
    state = torch_roundtrip(trainer.state_dict())
    rows += [trainer.step() for _ in range(3)]
    assert [r["stage"] for r in rows] == [0, 0, 1, 1]
    assert all(math.isfinite(r["test_fitness"]) for r in rows[1::2])
    assert trainer.best_team().shape == trainer.learner.candidates()[0].shape
    slots = [v for v in rows[0].values() if isinstance(v, torch.Tensor) and v.dim() == 1]
    assert slots and all(v.shape == (2,) and torch.isnan(v[1]) for v in slots)
    resumed = Trainer(cfg, torch.device("cpu"))
    resumed.load_state_dict(state)
    again = [resumed.step() for _ in range(3)]
    for a, b in zip(rows[1:], again):
        for key in a:
            if key != "wall_time":
                np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)


def torch_roundtrip(state):
    """``state`` written and read back as a checkpoint is."""
    import io

    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=False)


@pytest.mark.slow  # over 25 s on the 2-core machine
def test_resume_across_a_stage_change_equals_one_go(tmp_path, capsys):
    """mrpm train through the CLI: stages of one generation each (a cap of one env step);
    one generation, then resumed to four (the resumed run loads stage 1 and moves on to
    stage 2 itself), gives the metrics of four in one go. A run checkpointed in an earlier
    stage evaluates on the run's case."""
    sets = [a for s in ENTITY + [curriculum("{case: 1v1, max_env_steps: 1}",
                                            "{case: 1v2, max_env_steps: 1}", "{case: 2v3}"),
                                 "train.checkpoint_every=1"] for a in ("--set", s)]
    one, two = tmp_path / "one", tmp_path / "two"
    assert train([*sets, "--generations", "4", "--out", str(one)], capsys)[0] == 0
    assert train([*sets, "--generations", "1", "--out", str(two)], capsys)[0] == 0
    assert torch.load(two / "best_team.pt", weights_only=False)["n_def"] == 1  # 1v2's team
    code = main(["evaluate", str(two), "--episodes", "4", "--json", "-q",
                 "--out", str(tmp_path / "eval")])
    assert code == 0, capsys.readouterr().err
    capsys.readouterr()
    code, _, err = train_resume(two, 4, capsys)
    assert code == 0, err
    assert_same(metrics(one), metrics(two))
    assert metrics(one)["stage"].tolist() == [0, 1, 2, 2]


@pytest.mark.parametrize("sets, message", [
    (["net.encoder=mlp", curriculum("{case: 1v1, success_rate: 0.5}", "{case: 2v3}")],
     "train.curriculum needs net.encoder entity"),
    ([curriculum("{case: 1v1, success_rate: 0.5}", "{case: 3v5}")],
     "the last stage of train.curriculum must be the run's case 2v3, not 3v5"),
    ([curriculum("{case: 1v1}", "{case: 2v3}")],
     "train.curriculum[0] needs a success_rate or a max_env_steps to move on by"),
    ([curriculum("{case: 1v1, success_rate: 0.5}", "{case: 2v3, max_env_steps: 9}")],
     "train.curriculum[1] is the last stage"),
    ([curriculum("{case: 1v1, success_rate: 1.5}", "{case: 2v3}")],
     "train.curriculum[0].success_rate must be in [0, 1]"),
    ([curriculum("{case: 1v1, max_env_steps: -1}", "{case: 2v3}")],
     "train.curriculum[0].max_env_steps must be in 0..2^62"),
    ([curriculum("{case: 1x1, max_env_steps: 5}", "{case: 2v3}")],
     "train.curriculum[0].case: unknown case '1x1'"),
    ([curriculum("{case: 99v1, max_env_steps: 5}", "{case: 2v3}")],
     "train.curriculum[0].case 99v1: team sizes must be at most 64"),
    ([curriculum("{case: 1v1, patience: 3}", "{case: 2v3}")],
     "unknown key 'train.curriculum[0].patience'"),
    ([curriculum("{success_rate: 0.5}", "{case: 2v3}")], "train.curriculum[0] needs the key 'case'"),
    (["train.curriculum=1v1"], "train.curriculum must be a list"),
    (["train.curriculum=[1v1, 2v3]"], "section 'train.curriculum[0]' must be a mapping"),
    (["train.method=mappo", curriculum("{case: 1v1, success_rate: 0.5}", "{case: 2v3}")],
     "train.method mappo has no centralised critic with net.encoder entity"),
])
def test_bad_curricula_are_one_line_and_exit_2(sets, message, capsys):
    with pytest.raises(ConfigError, match=None) as exc:
        build_config("smoke", overrides=ENTITY + sets)
    assert str(exc.value).startswith(message), str(exc.value)
    argv = ["train", "--preset", "smoke", "-q"] + [a for s in ENTITY + sets for a in ("--set", s)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_the_curriculum_presets_play_the_cases_presets_scenes():
    """A stage plays the run's scene and rewards at its team sizes: those of the 2v3 and 3v5
    presets, which differ only in team sizes. 3v5-entity is 3v5 on the entity encoder with
    2v3's inputs; 3v5-curriculum is 3v5-entity with its stages and a 2-hour budget."""
    two, three = build_config("2v3").to_dict(), build_config("3v5").to_dict()
    entity, curr = build_config("3v5-entity").to_dict(), build_config("3v5-curriculum").to_dict()
    sizes = ("n_def", "n_int")
    assert {k: v for k, v in two["scene"].items() if k not in sizes} == {
        k: v for k, v in three["scene"].items() if k not in sizes}
    assert two["reward"] == three["reward"] == entity["reward"] == curr["reward"]
    assert three["scene"] == entity["scene"] == curr["scene"]
    assert entity["net"] == two["net"] | {"encoder": "entity"}
    assert entity["maddpg"] == two["maddpg"]
    assert {s: v for s, v in entity.items() if s not in ("net", "maddpg")} == {
        s: v for s, v in three.items() if s not in ("net", "maddpg")}
    assert [s["case"] for s in curr["train"]["curriculum"]] == ["1v1", "1v2", "2v3", "3v5"]
    assert {**curr, "train": None} == {**entity, "train": None}
    assert curr["train"]["max_minutes"] == 120
    assert yaml.safe_load(yaml.safe_dump(curr))["train"]["curriculum"][0]["success_rate"] == 0.9
