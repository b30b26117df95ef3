"""The learner protocol: a toy learner defined in this one file trains through the
generation loop; every method's learner is its own class."""

import math

import torch

from mrpm_cli.config import build_config
from mrpm_cli.learners.methods import LEARNERS
from mrpm_cli.learners.protocol import Played, episode_metrics
from mrpm_cli.learners.trainer import CORE_COLUMNS, Trainer
from mrpm_cli.policies.networks import TeamActors


class RandomWalk:
    """A toy method: one team, nudged by Gaussian noise after every generation."""

    columns = {"walk_fitness": "mean F_T of the team's episodes",
               "walk_step": "the norm of this generation's nudge"}
    records = False
    fresh_episodes = 3

    def __init__(self, cfg, device, features, generator):
        self.generator = generator
        self.actors = TeamActors.from_config(1, cfg.scene, cfg.net, device, generator, features)

    def episode_seeds(self, fresh):
        return fresh

    def policy(self):
        return lambda x, frame, state, obs: self.actors.act(x[None], None if frame is None else frame[None])[0]

    def learn(self, played: Played):
        nudge = 0.01 * torch.randn(self.actors.flat().shape, generator=self.generator)
        self.actors.load_flat(self.actors.flat() + nudge)
        fitness = episode_metrics(played.results, slice(None), "walk")["walk_fitness"]
        return {"walk_fitness": fitness, "walk_step": float(nudge.norm())}, 0

    def candidates(self):
        return self.actors.flat()

    def state_dict(self):
        return {"walk_team": self.actors.flat()}

    def load_state_dict(self, state):
        self.actors.load_flat(state["walk_team"])


def test_a_toy_learner_trains_through_the_loop_and_resumes():
    cfg = build_config("smoke", overrides=["train.test_every=2", "train.test_episodes=4"])
    trainer = Trainer(cfg, torch.device("cpu"), make_learner=RandomWalk)
    first = trainer.step()
    state = trainer.state_dict()
    second = trainer.step()
    assert set(first) == set(second) == set(CORE_COLUMNS) | set(RandomWalk.columns)
    assert [first["generation"], second["generation"]] == [0, 1]
    assert 3 <= first["env_steps"] < second["env_steps"] and second["grad_updates"] == 0
    assert math.isnan(first["test_fitness"]) and math.isfinite(second["test_fitness"])
    assert second["best_test_fitness"] == second["test_fitness"]  # the team became x*
    assert torch.equal(trainer.best_team(), trainer.learner.candidates()[0])
    resumed = Trainer(cfg, torch.device("cpu"), make_learner=RandomWalk)
    resumed.load_state_dict(state)
    again = resumed.step()
    assert {k: v for k, v in again.items() if k != "wall_time"} == {
        k: v for k, v in second.items() if k != "wall_time"}


def test_no_learner_inherits_another_learners_class():
    classes = set(LEARNERS.values())
    for cls in classes:
        assert not (set(cls.__mro__[1:]) & classes), cls
