"""MADDPG (Eqs. 9-10) for the defender team x_PG: one actor and one centralised critic per
defender, all n_def of each updated as one batched model.

- Critic i: Q_i(o_1..o_n, a_1..a_n), target y_i = r_i + gamma (1 - done_i) Q'_i(o', mu'(o')),
  bootstrapping cut where defender i's episode terminated (damaged, or every intruder done)
  but not at the time limit (Eq. 10). With ``maddpg.n_step`` = n > 1, r_i is the discounted
  sum of n rewards and gamma becomes gamma^m (``returns.py``).
- Actor i: maximise Q_i with only agent i's action re-sampled from mu_i(o_i), the other
  agents' actions from the buffer (Eq. 9).
- Every agent is sampled at the same buffer rows; a dead defender's rows are masked out of
  both losses; targets follow by soft updates.
- Options from TD3 (MATD3; off by default, as the paper): ``twin_critics`` trains a second
  set of critics on the same targets and takes the smaller of the two target values;
  ``target_noise`` smooths the target actions; ``policy_delay`` d updates the actor and
  every target only at every d-th gradient step.
- A scripted prior (``net.prior``; off by default, not in the paper): the actors' outputs
  are residuals on the prior's actions stored with each row (``policies/prior.py``); the
  targets and the actor loss add them before the critics see the actions.
- Demonstrations (DDPGfD, Nair et al. 2018; off by default): with a fixed ``demos`` buffer
  (filled by the trainer from a scripted teacher), every step's sample is
  ``batch_size`` replay rows plus ``demo_batch`` demonstration rows. Both losses use all
  of them; with ``bc_weight`` > 0 the actor loss adds the squared distance between the
  actor's action and the teacher's on the demonstration rows where Q_i rates the teacher's
  action above the actor's (the Q-filter), averaged over those rows.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from ..config import MADDPGConfig, NetConfig, SceneConfig
from ..policies.features import ObservationFeatures
from ..policies.networks import Critics, TeamActors, make_target, own_action_inputs, soft_update
from ..policies.prior import add_residual
from .buffer import Batch, ReplayBuffer

PREPARE_CHUNK = 50  # gradient steps whose samples go through the input features at once


class _Prepared(NamedTuple):
    """A sample and its network inputs: features, ego frames, played actions in those frames
    (the actions themselves without an ego frame)."""

    batch: Batch
    obs: Tensor
    next_obs: Tensor
    frame: Tensor | None
    next_frame: Tensor | None
    ego_actions: Tensor

    def slice(self, lo: int, hi: int) -> "_Prepared":
        rows = slice(lo, hi)
        cut = lambda x: None if x is None else x[rows]  # noqa: E731
        return _Prepared(Batch(*(cut(x) for x in self.batch)), *(cut(x) for x in self[1:]))


class MADDPG:
    """x_PG, its critics, their targets and optimisers, and the replay buffer."""

    def __init__(self, scene: SceneConfig, net: NetConfig, cfg: MADDPGConfig,
                 device: torch.device, generator: torch.Generator):
        self.cfg = cfg
        self.actor = TeamActors.from_config(1, scene, net, device, generator)
        self.critics = Critics.from_config(scene, net, device, generator)
        self.twins = (Critics.from_config(scene, net, device, generator) if cfg.twin_critics
                      else None)  # the second set of critics of twin_critics
        self.features = ObservationFeatures.from_config(scene, net, device)
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critics)
        self.twin_target = make_target(self.twins) if self.twins is not None else None
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, fused=True)
        # (critics, their target) for the critics and, with twin_critics, the twins
        self.critic_pairs = [(self.critics, self.critic_target)] + (
            [(self.twins, self.twin_target)] if self.twins is not None else [])
        self.critic_opt = torch.optim.Adam([p for c, _ in self.critic_pairs for p in c.parameters()],
                                           lr=cfg.lr_critic, fused=True)
        self.steps = 0  # gradient steps so far (for policy_delay)
        self.with_prior = net.prior != "none"  # actors are residuals on stored prior actions
        self.prior_scale = net.prior_scale
        self.buffer = ReplayBuffer(cfg.buffer_size, scene.n_def, scene.obs_dim, device=device,
                                   with_prior=self.with_prior)
        self.demos: ReplayBuffer | None = None  # fixed demonstrations, set by the trainer

    def explore(self, obs: Tensor, generator: torch.Generator) -> Tensor:
        """x_PG's actions with Gaussian exploration noise, clipped to [0, 1]: (B, n_def, 5)
        (under a prior, the residual that ``prior.with_prior`` adds to it)."""
        with torch.no_grad():
            a = self.actor.forward_team(obs, 0)
        noise = torch.randn(a.shape, generator=generator, device=generator.device)
        return (a + self.cfg.noise_std * noise.to(a.device)).clamp(0.0, 1.0)

    def update(self, generator: torch.Generator) -> dict[str, float]:
        """One gradient step of every critic and actor on one shared sample."""
        return self.updates(1, generator)[0]

    def updates(self, count: int, generator: torch.Generator) -> list[dict[str, float]]:
        """``count`` gradient steps, each on its own sample. The rows of up to
        ``PREPARE_CHUNK`` steps are drawn in one go (the same indices as one draw per step)
        and go through the input features together, which are per-row and so give the
        same values as step by step, at a fraction of the per-call overhead."""
        losses = []
        bs = self.cfg.batch_size
        n_demo = self.cfg.demo_batch if self.demos is not None else 0
        for start in range(0, count, PREPARE_CHUNK):
            k = min(PREPARE_CHUNK, count - start)
            batch = self.buffer.sample(k * bs, generator)
            if n_demo:  # step j's rows: its bs replay rows, then its n_demo demonstrations
                demo = self.demos.sample(k * n_demo, generator)
                batch = Batch(*(None if x is None else torch.cat(
                    [x.unflatten(0, (k, bs)), d.unflatten(0, (k, n_demo))], 1).flatten(0, 1)
                    for x, d in zip(batch, demo)))
            rows, n = self._prepare(batch), bs + n_demo
            losses += [self._step(rows.slice(j * n, (j + 1) * n), generator, n_demo)
                       for j in range(k)]
        return losses

    def _prepare(self, b: Batch) -> "_Prepared":
        # actors and critics share one input transform: apply it once per sampled row
        f = self.features
        frame, next_frame = f.frame(b.obs), f.frame(b.next_obs)  # None without an ego frame
        return _Prepared(b, f(b.obs, frame), f(b.next_obs, next_frame), frame, next_frame,
                         f.actions_to_ego(b.actions, frame))

    def _step(self, p: "_Prepared", generator: torch.Generator, n_demo: int) -> dict[str, float]:
        """One gradient step; the last ``n_demo`` rows of ``p`` are demonstrations."""
        cfg, b, f = self.cfg, p.batch, self.features
        live = b.mask.sum().clamp(min=1.0)
        with torch.no_grad():
            next_a = self.actor_target.forward_team(p.next_obs, 0, transformed=True,
                                                    frame=p.next_frame)
            if cfg.target_noise > 0:  # TD3's target policy smoothing
                noise = torch.randn(next_a.shape, generator=generator, device=generator.device)
                limit = 2.5 * cfg.target_noise
                next_a = (next_a + (cfg.target_noise * noise.to(next_a.device)).clamp(-limit, limit)
                          ).clamp(0.0, 1.0)
            if self.with_prior:
                next_a = add_residual(b.next_prior, next_a, self.prior_scale)
            discount = cfg.gamma ** b.horizon[:, None]  # gamma^m, m = 1 but for n-step rows
            next_q = [t(p.next_obs, next_a, transformed=True, frame=p.next_frame)
                      for _, t in self.critic_pairs]
            next_q = next_q[0] if len(next_q) == 1 else torch.minimum(*next_q)
            y = b.rewards + discount * (1 - b.done) * next_q
        qs = [c(p.obs, p.ego_actions, transformed=True, frame=p.frame, ego_actions=True)
              for c, _ in self.critic_pairs]  # each (batch, n_def)
        squares = [(b.mask * (q - y) ** 2).sum() for q in qs]
        critic_loss = (squares[0] if len(squares) == 1 else squares[0] + squares[1]) / live  # Eq. 10
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        if cfg.grad_clip > 0:
            for c, _ in self.critic_pairs:
                torch.nn.utils.clip_grad_norm_(c.parameters(), cfg.grad_clip)
        self.critic_opt.step()
        self.steps += 1
        stats = {"critic_loss": float(critic_loss.detach()),
                 "q_mean": float((b.mask * qs[0].detach()).sum() / live)}
        if self.steps % cfg.policy_delay:
            return stats | {"actor_loss": float("nan")}

        logits = self.actor.forward_team(p.obs, 0, logits=True, transformed=True)
        # agent i's fresh action, as the critics see it (through the world frame, as played)
        played = f.actions_to_world(torch.sigmoid(logits), p.frame)
        if self.with_prior:
            played = add_residual(b.prior, played, self.prior_scale)
        fresh = f.actions_to_ego(played, p.frame)
        q_pi = self.critics(p.obs, own_action_inputs(p.ego_actions, fresh), transformed=True,
                            frame=p.frame, ego_actions=True)  # Eq. 9
        actor_loss = -(b.mask * q_pi).sum() / live
        if cfg.action_reg > 0:  # keeps the sigmoid out of saturation (as MADDPG's own code)
            actor_loss = actor_loss + cfg.action_reg * (b.mask[..., None] * logits ** 2).sum() / live
        if cfg.bc_weight > 0 and n_demo:
            actor_loss = actor_loss + cfg.bc_weight * self._cloning_loss(p, fresh, q_pi, n_demo)
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.grad_clip)
        self.actor_opt.step()

        soft_update(self.actor_target, self.actor, cfg.tau)
        for c, t in self.critic_pairs:
            soft_update(t, c, cfg.tau)
        return stats | {"actor_loss": float(actor_loss.detach())}

    def _cloning_loss(self, p: "_Prepared", fresh: Tensor, q_pi: Tensor, n_demo: int) -> Tensor:
        """Q-filtered behaviour cloning on the last ``n_demo`` rows: the mean, over the
        (row, defender) pairs where Q_i(o, a_teacher) > Q_i(o, mu(o)), of
        |mu_i(o_i) - a_teacher,i|^2 in the critics' action frame."""
        d = slice(-n_demo, None)
        frame = None if p.frame is None else p.frame[d]
        with torch.no_grad():
            q_teacher = self.critics(p.obs[d], p.ego_actions[d], transformed=True, frame=frame,
                                     ego_actions=True)
            keep = (q_teacher > q_pi[d]) & (p.batch.mask[d] > 0)
        err = (fresh[d] - p.ego_actions[d]).square().sum(-1)
        return (keep * err).sum() / keep.sum().clamp(min=1)

    def state_dict(self) -> dict:
        twins = ({"twins": self.twins.state_dict(), "twin_target": self.twin_target.state_dict()}
                 if self.twins is not None else {})
        return twins | {"actor": self.actor.state_dict(), "critics": self.critics.state_dict(),
                "actor_target": self.actor_target.state_dict(),
                "critic_target": self.critic_target.state_dict(),
                "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "buffer": self.buffer.state_dict(), "steps": self.steps}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critics.load_state_dict(state["critics"])
        if self.twins is not None:
            self.twins.load_state_dict(state["twins"])
            self.twin_target.load_state_dict(state["twin_target"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.buffer.load_state_dict(state["buffer"])
        self.steps = int(state.get("steps", 0))
