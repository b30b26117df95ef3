"""One iteration of MAPPO or IPPO (``learners/ppo.py``), with the ``Trainer``'s interface.

An iteration (a row of metrics.h5, counted as a generation) plays ``ppo.episodes`` fresh
training episodes to their end with the stochastic policy, all in one scene batch; the
rewards of the configured variant (r_rev is known once an episode has ended), the
critics' values of every step and GAE(lambda) give advantages and returns; then
``ppo.epochs`` passes of minibatch steps update actor and critics. A dead defender's
steps are masked out of every loss. Tests, x*, checkpoints and the counters are the
``Trainer``'s: x* is the noise-free team sigmoid(mean).
"""

from __future__ import annotations

import math
import time

import torch
from torch import Tensor

from .. import rng
from ..config import Config
from ..rewards import variant_reward
from ..scene.rollout import EpisodeResults, play
from .ppo import PPO
from .returns import gae
from .trainer import Trainer

PPO_METHODS = ("mappo", "ippo")


class OnPolicyTrainer(Trainer):
    """MAPPO (centralised critics) or IPPO (each defender's critic on its own inputs)."""

    def __init__(self, cfg: Config, device: torch.device):
        super().__init__(cfg, device)
        self.ppo = PPO(cfg.scene, cfg.net, cfg.ppo, self.method == "mappo", self.features,
                       device, self.gen)

    def step(self) -> dict[str, float | Tensor]:
        t0 = time.perf_counter()
        cfg, g, n = self.cfg, self.generation, self.cfg.ppo.episodes
        seeds = rng.train_seeds(cfg.train.seed, g * n, n, self.device)
        record: list[tuple[Tensor, Tensor | None, Tensor]] = []
        res = play(self.env, self._policy(record), seeds, cfg.reward, record=True)
        self.env_steps += int(res.final_state.end_step.sum())
        batch = self._batch(res, record)
        stats, steps = self.ppo.update(batch, self.gen, self._lr())
        self.grad_updates += steps
        row: dict[str, float | Tensor] = {
            "fitness_max": float(res.team_fitness.mean()),
            "fitness_mean": float(res.team_fitness.mean()),
            "reward_full_mean": float(res.team_reward_full.mean()),
            "reward_mean": float(res.team_reward.mean()),
            "train_success_rate": float(res.success.float().mean()),
            "de_accept_rate": math.nan,
            "member_fitness_max": res.member_fitness.mean(0).cpu(),
            "pg_fitness": float(res.team_fitness.mean()),
            "pg_reward_full": float(res.team_reward_full.mean()),
            "pg_success_rate": float(res.success.float().mean()),
            "action_std": float(self.ppo.actor.std().detach().mean()),
            "critic_loss": stats.get("critic_loss", math.nan),
            "actor_loss": stats.get("actor_loss", math.nan),
            "entropy": stats.get("entropy", math.nan),
            "approx_kl": stats.get("approx_kl", math.nan),
            "clip_fraction": stats.get("clip_fraction", math.nan)}
        return self._end_generation(row, t0)

    def _policy(self, record: list):
        """The stochastic scene policy: network inputs once per step, a Gaussian sample of
        pre-sigmoid values per defender, sigmoid, and the turn into the world frame;
        (inputs, frame, sample) of every step appended to ``record``."""
        actor = self.ppo.actor

        def policy(state, obs: Tensor) -> Tensor:
            x, frame = self.features.inputs(obs)
            u = actor.sample(x, self.gen)
            record.append((x, frame, u))
            a = torch.sigmoid(u)
            return self.features.commands.to_world(a, frame)

        return policy

    def _batch(self, res: EpisodeResults, record: list) -> dict[str, Tensor]:
        """Every (episode, step) with a live defender as one row of the update's samples."""
        p, rec, terms = self.cfg.ppo, res.record, res.terms
        last = self.features.inputs(rec.obs[:, -1])[0]
        x = torch.stack([r[0] for r in record] + [last], 1)  # (B, K+1, n_def, F)
        u = torch.stack([r[2] for r in record], 1)  # (B, K, n_def, 5)
        live = terms.mask  # (B, K, n_def): defender i acted at step k
        rows = live.any(-1)  # (B, K)
        # V where a defender acts, and one step after (the bootstrap): not on finished episodes
        none = torch.zeros_like(rows[:, :1])
        needed = torch.cat([rows, none], 1) | torch.cat([none, rows], 1)  # (B, K+1)
        values = x.new_zeros(x.shape[:-1])  # (B, K+1, n_def)
        values[needed] = self.ppo.values(x[needed])
        reward = variant_reward(terms, self.cfg.reward.variant)
        adv, ret = gae(reward, values, rec.terminal, live, p.gamma, p.gae_lambda)
        xs = x[:, :-1][rows]
        with torch.no_grad():
            logp = self.ppo.actor.log_prob(self.ppo.actor.mean(xs), u[rows])
        return {"x": xs, "u": u[rows], "logp": logp, "adv": adv[rows], "ret": ret[rows],
                "value": values[:, :-1][rows], "mask": live[rows].float()}

    def _lr(self) -> float:
        """ppo.lr, annealed linearly to 0 over the run's budget with ppo.anneal_lr: the
        larger of the fractions of train.generations and train.max_env_steps done (not of
        train.max_minutes, which would make runs depend on the machine's speed)."""
        p, t = self.cfg.ppo, self.cfg.train
        if not p.anneal_lr:
            return p.lr
        done = self.generation / t.generations
        if t.max_env_steps > 0:
            done = max(done, self.env_steps / t.max_env_steps)
        return p.lr * max(1.0 - done, 0.0)

    def candidates(self) -> Tensor:
        return self.ppo.actor.team_flat()[None]

    def state_dict(self) -> dict:
        return super().state_dict() | {"ppo": self.ppo.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.ppo.load_state_dict(state["ppo"])


def make_trainer(cfg: Config, device: torch.device) -> Trainer:
    """The learner of ``cfg.train.method``."""
    return (OnPolicyTrainer if cfg.train.method in PPO_METHODS else Trainer)(cfg, device)
