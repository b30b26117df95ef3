"""DE alone (``--method de``), and the population of MRPM and MRPM-we (``mrpm.py``).

A generation: every parent team and every DE trial team plays K
(``train.episodes_per_team``) episodes, parent i and trial i on the same fresh episode
seeds, noise-free. Fitness is the mean F_T over those episodes, so every comparison is
between fitness from fresh, shared episodes (the noisy-fitness rule of SPEC §4, ``de.py``);
DE selection (Eq. 8's one-to-one greedy choice) makes the new population, and mutation
and crossover (Eqs. 7-8) the next trials. Parents and trials live in one stacked module of
2 n_p teams, so the whole population acts in one forward pass.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ...config import Config
from ...policies.features import ObservationFeatures
from ...policies.networks import TeamActors, resize_teams
from ...scene.rollout import EpisodeResults
from .. import de
from ..protocol import Act, Played


class DELearner:
    """The population (n_p parents), its trials and their fitness."""

    columns = {
        "pop_fitness_max": "the population's best team fitness F_T after DE selection",
        "pop_fitness_mean": "the population's mean team fitness F_T after DE selection",
        "pop_member_fitness_max": "per defender slot, the best member fitness F_m in the "
                                  "population after DE selection",
        "pop_reward_full": "mean team reward R_T of the parents' and trials' episodes, full reward",
        "pop_reward": "mean team reward R_T of the parents' and trials' episodes, the "
                      "configured variant",
        "pop_success_rate": "success rate of the parents' and trials' episodes",
        "de_accept_rate": "share of trials that replaced their parent",
    }
    records = False

    def __init__(self, cfg: Config, device: torch.device, features: ObservationFeatures,
                 generator: torch.Generator):
        self.generator, self.n_def = generator, cfg.scene.n_def
        self.n_parents = cfg.de.population
        self.episodes_per_team = cfg.train.episodes_per_team
        self.params = de.DEParams.from_config(cfg.de)
        self.actors = TeamActors.from_config(2 * self.n_parents, cfg.scene, cfg.net, device,
                                             generator, features)
        self.pop = self.actors.flat()[: self.n_parents].clone()
        self.trial = de.ask(self.pop, generator, self.params)
        self.actors.load_flat(torch.cat([self.pop, self.trial]))
        self.fitness: Tensor | None = None  # the population's, measured this generation
        self.fresh_episodes = self.n_parents * self.episodes_per_team
        self.n_episodes = 2 * self.fresh_episodes  # parents' and trials'

    def episode_seeds(self, fresh: Tensor) -> Tensor:
        return fresh.repeat(2)  # trial i plays parent i's episodes

    def policy(self) -> Act:
        return self.act

    def act(self, x: Tensor, frame: Tensor | None, state, obs) -> Tensor:
        """Every parent's and trial's actions, noise-free, on its own episodes' inputs
        (team-major rows: the episodes of team p are rows [p B', (p+1) B'))."""
        return self.actors.to_world(self.own_actions(x), frame)

    def own_actions(self, x: Tensor) -> Tensor:
        """``act`` in each actor's own frame (before ``to_world``): (B, n_def, 5)."""
        teams = self.actors.n_teams
        a = self.actors.own_actions(x.reshape((teams, x.shape[0] // teams) + x.shape[1:]))
        return a.reshape(x.shape[0], *a.shape[2:])

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        metrics = self.select(played.results)
        self.next_trials()
        return metrics, 0

    def select(self, res: EpisodeResults) -> dict[str, float | Tensor]:
        """DE selection on the parents' and trials' episodes (the batch's first
        ``n_episodes``); the survivors' fitness becomes ``fitness`` and their member
        fitness ``member_fitness`` (n_p, n_def)."""
        parents, n = self.n_parents, self.n_episodes  # teams 0..parents-1, then the trials
        fit = res.team_fitness[:n].reshape(2 * parents, -1).mean(1)  # over each team's K
        member = res.member_fitness[:n].reshape(2 * parents, -1, self.n_def).mean(1)
        accept = de.accept(fit[:parents], fit[parents:])
        self.pop, self.fitness = de.tell(self.pop, fit[:parents], self.trial, fit[parents:])
        self.member_fitness = torch.where(accept[:, None], member[parents:], member[:parents])
        return {"pop_fitness_max": float(self.fitness.max()),
                "pop_fitness_mean": float(self.fitness.mean()),
                "pop_member_fitness_max": self.member_fitness.amax(0).cpu(),
                "pop_reward_full": float(res.team_reward_full[:n].mean()),
                "pop_reward": float(res.team_reward[:n].mean()),
                "pop_success_rate": float(res.success[:n].float().mean()),
                "de_accept_rate": float(accept.float().mean())}

    def next_trials(self) -> None:
        """Mutation and crossover: the trials of the next generation."""
        self.trial = de.ask(self.pop, self.generator, self.params)
        self.actors.load_flat(torch.cat([self.pop, self.trial]))

    def next_stage(self, cfg: Config, features: ObservationFeatures) -> None:
        """Parents and trials as teams of the next curriculum stage's case (slot k: the
        actor of slot k mod n_def, ``curriculum.py``); no fitness until they have played."""
        n_def = cfg.scene.n_def
        self.pop = resize_teams(self.pop, self.n_def, n_def)
        self.trial = resize_teams(self.trial, self.n_def, n_def)
        self.n_def, self.fitness = n_def, None
        self.actors = TeamActors.from_config(2 * self.n_parents, cfg.scene, cfg.net,
                                             self.pop.device, torch.Generator(), features)
        self.actors.load_flat(torch.cat([self.pop, self.trial]))  # (the init is overwritten)

    def candidates(self) -> Tensor:
        """The population's best by its last measured fitness (all of it before any)."""
        if self.fitness is None:
            return self.pop
        return self.pop[int(self.fitness.argmax())][None]

    def state_dict(self) -> dict:
        return {"pop": self.pop, "trial": self.trial, "last_fitness": self.fitness}

    def load_state_dict(self, state: dict) -> None:
        device = self.pop.device
        self.pop, self.trial = state["pop"].to(device), state["trial"].to(device)
        self.fitness = state["last_fitness"]
        self.actors.load_flat(torch.cat([self.pop, self.trial]))
