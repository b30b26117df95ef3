"""A learned team plays by itself (issue 41): while its policy runs in `mrpm evaluate`,
``assign``'s plan enumeration and ``lookahead``'s simulations refuse to run
(``policies/teachers.py``), and a plan-level team's evaluation passes that guard."""

from __future__ import annotations

import pytest
import torch

from mrpm_cli.cli.app import main
from mrpm_cli.evaluation import evaluate_policy
from mrpm_cli.policies.assign import Assign
from mrpm_cli.policies.lookahead import Lookahead
from mrpm_cli.policies.plan import PlanCommands
from mrpm_cli.policies.teachers import TeacherCalled
from mrpm_cli.runs.teams import best_team_policy
from train_runs import train

DAGGER = ["train.method=dagger", "net.action=plan", "net.sort_intruders=true",
          "dagger.episodes=4", "dagger.label_every=60", "dagger.updates=5",
          "dagger.teacher=lookahead", "train.test_episodes=4"]


@pytest.fixture(scope="module")
def plan_team(tmp_path_factory):
    """A plan-level team trained one generation on lookahead's labels (the teacher ran
    in training, outside the team's steps)."""
    run = tmp_path_factory.mktemp("teachers") / "run"
    code = main(["train", "--preset", "smoke", "-q", "-g", "1", "--out", str(run),
                 *[a for s in DAGGER for a in ("--set", s)]])
    assert code == 0
    return run


def test_a_plan_level_team_is_evaluated_without_its_teachers(plan_team, capsys):
    code = main(["evaluate", str(plan_team), "-n", "32", "-q", "--json"])
    assert code == 0, capsys.readouterr().err


@pytest.mark.parametrize("teacher", ["assign", "lookahead"])
def test_a_teacher_asked_inside_the_learned_teams_step_refuses(plan_team, teacher, monkeypatch):
    """The same evaluation with the team's controller made to consult a teacher first."""
    cfg, policy = best_team_policy(plan_team, torch.device("cpu"))
    fly = PlanCommands.fly

    def consulting(self, state, *choice):
        if teacher == "assign":
            Assign(cfg.scene).decide(state)
        else:
            Lookahead(cfg.scene).label(state)
        return fly(self, state, *choice)

    monkeypatch.setattr(PlanCommands, "fly", consulting)
    with pytest.raises(TeacherCalled, match=teacher):
        evaluate_policy(cfg, lambda env: policy, 8, 0, torch.device("cpu"), quiet=True)


def test_the_teachers_still_play_themselves_and_label_outside_a_team(plan_team, capsys):
    for name in ("assign", "lookahead"):
        code = main(["evaluate", "--baseline", name, "--preset", "smoke", "-n", "8", "-q",
                     "--out", str(plan_team.parent / f"eval-{name}")])
        assert code == 0, capsys.readouterr().err
