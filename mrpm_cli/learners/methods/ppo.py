"""MAPPO and IPPO (``--method mappo`` / ``ippo``; ``learners/ppo.py``).

An iteration (a row of metrics.h5, counted as a generation) plays ``ppo.episodes`` fresh
training episodes to their end with the stochastic policy, all in one scene batch; the
rewards of the configured variant (r_rev is known once an episode has ended), the
critics' values of every step and GAE(lambda) give advantages and returns; then
``ppo.epochs`` passes of minibatch steps update actor and critics. A dead defender's
steps are masked out of every loss. x* is the noise-free team sigmoid(mean).

Plan-level actors (``net.action: plan``): a categorical choice per defender, flown by its
mode's controller; x* is the argmax team. ``ppo.init_from`` starts the actors from another
run's x* (a DAgger run's student, say), ``ppo.critic_warmup`` iterations then train the
critics alone with the actors frozen (PIRLNav's warm-up), and after them a
behaviour-cloning term toward the starting team, weight ``ppo.bc_coef`` times
``ppo.bc_decay`` per iteration, keeps the actors near it while the critics' advantages
are still poor (Nair et al. 2018, Kickstarting).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch
from torch import Tensor

from ...config import Config, ConfigError
from ...policies.features import ObservationFeatures
from ...policies.plan import PlanCommands
from ...runs.teams import best_team_actors
from ...rewards import variant_reward
from ..ppo import PPO, PlanActor
from ..protocol import Act, Played, episode_columns, episode_metrics
from ..returns import gae


class PPOLearner:
    """MAPPO (centralised critics) or IPPO (each defender's critic on its own inputs)."""

    columns = episode_columns("pg", "the policy's stochastic training episodes") | {
        "action_std": "the policy's mean standard deviation (pre-sigmoid)",
        "critic_loss": "mean value loss over the iteration's minibatch steps",
        "actor_loss": "mean clipped-surrogate loss over the iteration's minibatch steps",
        "entropy": "mean entropy of the policy over the iteration's minibatch steps",
        "approx_kl": "mean approximate KL divergence from the rollout's policy over the "
                     "iteration's minibatch steps",
        "clip_fraction": "mean share of clipped probability ratios over the iteration's "
                         "minibatch steps",
        "bc_loss": "mean cross-entropy from the starting team's choices (ppo.init_from) over "
                   "the iteration's minibatch steps (NaN without the behaviour-cloning term)",
        "bc_weight": "the behaviour-cloning term's weight this iteration (ppo.bc_coef "
                     "decayed; 0 without it)",
        "actor_frozen": "1 in the critics' warm-up iterations (ppo.critic_warmup), else 0",
    }
    records = True

    def __init__(self, cfg: Config, device: torch.device, features: ObservationFeatures,
                 generator: torch.Generator):
        self.cfg, self.features, self.generator = cfg, features, generator
        self.fresh_episodes = cfg.ppo.episodes
        self.plan = PlanCommands.from_config(cfg, features)
        self.ppo = PPO(cfg.scene, cfg.net, cfg.ppo, cfg.train.method == "mappo", features,
                       device, generator, self.plan)
        self.start = None  # the starting team's actor (ppo.init_from), for the BC term
        if cfg.ppo.init_from:
            self.start = self._started_from(cfg.ppo.init_from)
        # this generation's samples, per step: pre-sigmoid values, or plan-level classes
        self._samples: list[Tensor] = []

    def episode_seeds(self, fresh: Tensor) -> Tensor:
        return fresh

    def policy(self) -> Act:
        """A Gaussian sample of pre-sigmoid values per defender (kept for ``learn``),
        sigmoid, and the turn into the world frame."""
        self._samples = []

        def act(x: Tensor, frame: Tensor | None, state, obs) -> Tensor:
            if self.plan is not None:  # the masked logits once: the draw and who is open
                with torch.no_grad():
                    logits = self.ppo.actor.mean(x)
                    k = PlanActor.draw(logits, self.generator)
                self._samples.append(k)
                open_ = (logits > PlanActor.MASKED).any(-1)
                return self.plan.fly(state, *self.plan.decode(k, open_, obs))
            u = self.ppo.actor.sample(x, self.generator)
            self._samples.append(u)
            return self.features.commands.to_world(torch.sigmoid(u), frame)

        return act

    def _started_from(self, run: str):
        """Load x* of the run folder ``run`` into the actors; a frozen copy of them."""
        src, team = best_team_actors(Path(run), self.ppo.actor.team.device, case=self.cfg.scene.case)
        theirs, ours = asdict(src.net), asdict(self.cfg.net)
        for key in ours:
            if key != "critic_width" and theirs[key] != ours[key]:
                raise ConfigError(f"ppo.init_from {run}: its team has net.{key} "
                                  f"{theirs[key]!r}, this run {ours[key]!r}")
        self.ppo.actor.team.load_flat(team.flat())
        start = PlanActor(self.cfg.scene, self.cfg.net, self.features, self.plan,
                          self.ppo.actor.team.device, torch.Generator())
        start.team.load_flat(team.flat())
        return start.requires_grad_(False)

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        p, g = self.cfg.ppo, played.generation
        frozen = g < p.critic_warmup
        bc = p.bc_coef * p.bc_decay ** max(g - p.critic_warmup, 0) if self.start is not None else 0.0
        batch = self._batch(played, bc > 0)
        stats, steps = self.ppo.update(batch, self.generator,
                                       self.learning_rate(played.generation, played.env_steps),
                                       bc, frozen)
        std = float("nan") if self.plan is not None else float(self.ppo.actor.std().detach().mean())
        return (episode_metrics(played.results, slice(None), "pg")
                | {"action_std": std, "bc_weight": bc, "actor_frozen": float(frozen)}
                | {k: stats.get(k, float("nan")) for k in
                   ("critic_loss", "actor_loss", "entropy", "approx_kl", "clip_fraction")}
                | {"bc_loss": stats["bc_loss"] if bc > 0 else float("nan")}), steps

    def _batch(self, played: Played, cloning: bool = False) -> dict[str, Tensor]:
        """Every (episode, step) with a live defender as one row of the update's samples
        (with ``cloning``, the starting team's class probabilities too)."""
        p, terms, rec = self.cfg.ppo, played.results.terms, played.results.record
        x = played.stacked_inputs(self.features)[0]  # (B, K+1, n_def, F)
        u = torch.stack(self._samples, 1)  # (B, K, n_def, 5), or classes (B, K, n_def)
        live = terms.mask  # (B, K, n_def): defender i acted at step k
        rows = live.any(-1)  # (B, K)
        # V where a defender acts, and one step after (the bootstrap): not on finished episodes
        none = torch.zeros_like(rows[:, :1])
        needed = torch.cat([rows, none], 1) | torch.cat([none, rows], 1)  # (B, K+1)
        values = x.new_zeros(x.shape[:-1])  # (B, K+1, n_def)
        values[needed] = self.ppo.values(x[needed])
        reward = self._rewards(played, live)
        adv, ret = gae(reward, values, rec.terminal, live, p.gamma, p.gae_lambda)
        xs = x[:, :-1][rows]
        with torch.no_grad():
            logp = self.ppo.actor.log_prob(self.ppo.actor.mean(xs), u[rows])
        batch = {"x": xs, "u": u[rows], "logp": logp, "adv": adv[rows], "ret": ret[rows],
                 "value": values[:, :-1][rows], "mask": live[rows].float()}
        if cloning:
            with torch.no_grad():
                batch["start_p"] = torch.softmax(self.start.mean(xs), -1)
        return batch

    def _rewards(self, played: Played, live: Tensor) -> Tensor:
        """The rewards PPO maximises (B, K, n_def): the configured variant's, or with
        ppo.reward success 1 at each defender's last live step of a won episode."""
        terms = played.results.terms
        if self.cfg.ppo.reward == "variant":
            return variant_reward(terms, self.cfg.reward.variant)
        after = torch.cat([live[:, 1:], torch.zeros_like(live[:, :1])], 1)
        last = live & ~after
        return (last & played.results.success[:, None, None]).to(terms.usual.dtype)

    def learning_rate(self, generation: int, env_steps: int) -> float:
        """ppo.lr, annealed linearly to 0 over the run's budget with ppo.anneal_lr: the
        larger of the fractions of train.generations and train.max_env_steps done (not of
        train.max_minutes, which would make runs depend on the machine's speed)."""
        p, t = self.cfg.ppo, self.cfg.train
        if not p.anneal_lr:
            return p.lr
        done = generation / t.generations
        if t.max_env_steps > 0:
            done = max(done, env_steps / t.max_env_steps)
        return p.lr * max(1.0 - done, 0.0)

    def next_stage(self, cfg: Config, features: ObservationFeatures) -> None:
        """Actor and critics for the next curriculum stage's case (``PPO.resized``)."""
        self.cfg, self.features = cfg, features
        self.ppo = self.ppo.resized(cfg.scene, cfg.net, features)

    def candidates(self) -> Tensor:
        return self.ppo.actor.team_flat()[None]

    def state_dict(self) -> dict:
        # the starting team is read from ppo.init_from again on resume (it must stay)
        return {"ppo": self.ppo.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.ppo.load_state_dict(state["ppo"])
