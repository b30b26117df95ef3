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
- The buffer holds every row's network inputs, computed once when the step was played, so
  an update is its networks' matrix products (``buffer.py``).
- Options from TD3 (MATD3; off by default, as the paper): ``twin_critics`` trains a second
  set of critics on the same targets and takes the smaller of the two target values;
  ``target_noise`` smooths the target actions; ``policy_delay`` d updates the actor and
  every target only at every d-th gradient step.
- A distributional critic (``critic_atoms`` > 1, C51; off by default): each critic gives a
  categorical distribution over ``critic_atoms`` values on [v_min, v_max]; the target
  distribution is r + gamma^m (1 - done) z projected back onto the support (``project``),
  taken from the twin whose mean is the smaller, and the loss is the cross-entropy. The
  actor maximises the distribution's mean.
"""

from __future__ import annotations

from contextlib import contextmanager

import torch
from torch import Tensor

from ..config import MADDPGConfig, NetConfig, SceneConfig
from ..policies.features import ObservationFeatures
from ..policies.networks import Critics, TeamActors, make_target, soft_update
from .buffer import Batch, ReplayBuffer
from .curriculum import resized_adam, slot_index, take_slots


@contextmanager
def _frozen(module: torch.nn.Module):
    """``module``'s parameters need no gradient inside: a graph built there computes the
    gradients of its inputs only (the actor step would otherwise also compute the critics'
    weight gradients, ~10 % of an update, that the next critic step discards)."""
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class MADDPG:
    """x_PG, its critics, their targets and optimisers, and the replay buffer."""

    def __init__(self, scene: SceneConfig, net: NetConfig, cfg: MADDPGConfig,
                 device: torch.device, generator: torch.Generator,
                 features: ObservationFeatures | None = None):
        self.cfg = cfg
        self.features = features or ObservationFeatures.from_config(scene, net, device)
        self.actor = TeamActors.from_config(1, scene, net, device, generator, self.features)
        atoms = cfg.critic_atoms
        self.critics = Critics.from_config(scene, net, device, generator, atoms, self.features)
        self.twins = (Critics.from_config(scene, net, device, generator, atoms, self.features)
                      if cfg.twin_critics else None)  # the second set of critics of twin_critics
        self.actor_target = make_target(self.actor)
        self.critic_target = make_target(self.critics)
        self.twin_target = make_target(self.twins) if self.twins is not None else None
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, fused=True)
        # (critics, their target) for the critics and, with twin_critics, the twins
        self.critic_pairs = [(self.critics, self.critic_target)] + (
            [(self.twins, self.twin_target)] if self.twins is not None else [])
        self.critic_opt = torch.optim.Adam([p for c, _ in self.critic_pairs for p in c.parameters()],
                                           lr=cfg.lr_critic, fused=True)
        self.support = (torch.linspace(cfg.v_min, cfg.v_max, atoms, device=device)
                        if atoms > 1 else None)
        self.steps = 0  # gradient steps so far (for policy_delay)
        self.buffer = ReplayBuffer(cfg.buffer_size, scene.n_def, self.features.out_dim,
                                   self.features.frame_dim, device=device)

    def resized(self, scene: SceneConfig, net: NetConfig,
                features: ObservationFeatures) -> "MADDPG":
        """This MADDPG for another case's team sizes (entity encoder, ``curriculum.py``):
        x_PG's slot k, with its target and Adam moments, takes slot k mod n_def; the
        critics, their targets and optimiser carry over as they are (one shared network);
        the replay buffer starts empty."""
        new = MADDPG(scene, net, self.cfg, self.buffer.device, torch.Generator(), features)
        idx = slot_index(self.actor.n_def, scene.n_def)
        slots = lambda t: take_slots(t, idx)  # noqa: E731
        state = self.state_dict()
        for key in ("actor", "actor_target"):
            state[key] = {k: slots(v) for k, v in state[key].items()}
        state["actor_opt"] = resized_adam(state["actor_opt"], [slots] * len(state["actor"]))
        state["buffer"] = new.buffer.state_dict()
        new.load_state_dict(state)
        return new

    # ------------------------------------------------------------------ acting
    def explore(self, x: Tensor, frame: Tensor | None, generator: torch.Generator,
                noise_std: Tensor | float | None = None) -> Tensor:
        """x_PG's world-frame actions (B, n_def, 5) on network inputs x (B, n_def, F) with
        Gaussian noise (std ``noise_std``: a float, or one per episode (B,); default
        ``maddpg.noise_std``) on the actor's outputs, clipped to [0, 1]."""
        return self.actor.to_world(self.explore_own(x, generator, noise_std), frame)

    def explore_own(self, x: Tensor, generator: torch.Generator,
                    noise_std: Tensor | float | None = None) -> Tensor:
        """``explore`` in the actor's own frame (before ``to_world``)."""
        std = self.cfg.noise_std if noise_std is None else noise_std
        if torch.is_tensor(std):
            std = std.to(x.device)[:, None, None]
        with torch.no_grad():
            a = torch.sigmoid(self.actor.logits(x[None])[0])
        noise = torch.randn(a.shape, generator=generator, device=generator.device).to(a.device)
        return (a + std * noise).clamp(0.0, 1.0)

    def noise_scales(self, n: int, generator: torch.Generator) -> Tensor | float:
        """Exploration stds for n episodes: uniform in [noise_std_min, noise_std] each, or
        ``noise_std`` for all when noise_std_min < 0."""
        lo, hi = self.cfg.noise_std_min, self.cfg.noise_std
        if lo < 0:
            return hi
        u = torch.rand(n, generator=generator, device=generator.device)
        return lo + (hi - lo) * u

    def critic_actions(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """The actor's outputs (..., n_def, 5), in its own frame -> the action as played,
        in the frame the critics see it (the same frame; the round trip through the world
        frame clips the command and applies velocity control)."""
        return self.features.commands.as_played(actions, frame)

    # ------------------------------------------------------------------ learning
    def update(self, generator: torch.Generator) -> dict[str, float]:
        """One gradient step of every critic and actor on one shared sample."""
        return self.updates(1, generator)[0]

    def updates(self, count: int, generator: torch.Generator) -> list[dict[str, float]]:
        """``count`` gradient steps, each on its own sample of ``batch_size`` rows."""
        return [self._step(self.buffer.sample(self.cfg.batch_size, generator), generator)
                for _ in range(count)]

    def _value(self, out: Tensor) -> Tensor:
        """Critic outputs -> Q values (B, n_def): the scalar, or the distribution's mean."""
        if self.support is None:
            return out
        return torch.softmax(out, -1) @ self.support

    def _step(self, b: Batch, generator: torch.Generator) -> dict[str, float]:
        cfg = self.cfg
        live = b.mask.sum().clamp(min=1.0)
        with torch.no_grad():
            next_a = torch.sigmoid(self.actor_target.logits(b.next_inputs[None])[0])
            if cfg.target_noise > 0:  # TD3's target policy smoothing
                noise = torch.randn(next_a.shape, generator=generator, device=generator.device)
                limit = 2.5 * cfg.target_noise
                next_a = (next_a + (cfg.target_noise * noise.to(next_a.device)).clamp(-limit, limit)
                          ).clamp(0.0, 1.0)
            next_a = self.critic_actions(next_a, b.next_frame)
            discount = (cfg.gamma ** b.horizon[:, None]) * (1 - b.done)  # gamma^m, 0 at an end
            outs = [t(b.next_inputs, next_a, b.next_frame) for _, t in self.critic_pairs]
            target = self._target(outs, b.rewards, discount)
        qs = [c(b.inputs, b.actions, b.frame) for c, _ in self.critic_pairs]
        losses = [self._critic_loss(q, target, b.mask) for q in qs]
        critic_loss = (losses[0] if len(losses) == 1 else losses[0] + losses[1]) / live  # Eq. 10
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        if cfg.grad_clip > 0:
            for c, _ in self.critic_pairs:
                torch.nn.utils.clip_grad_norm_(c.parameters(), cfg.grad_clip)
        self.critic_opt.step()
        self.steps += 1
        stats = {"critic_loss": float(critic_loss.detach()),
                 "q_mean": float((b.mask * self._value(qs[0].detach())).sum() / live)}
        if self.steps % cfg.policy_delay:
            return stats | {"actor_loss": float("nan")}

        logits = self.actor.logits(b.inputs[None])[0]
        fresh = self.critic_actions(torch.sigmoid(logits), b.frame)  # agent i's, as played
        with _frozen(self.critics):  # the actor's gradient only: no critic weight gradients
            q_pi = self._value(self.critics(b.inputs, b.actions, b.frame, own=fresh))  # Eq. 9
        actor_loss = -(b.mask * q_pi).sum() / live
        if cfg.action_reg > 0:  # keeps the sigmoid out of saturation (as MADDPG's own code)
            actor_loss = actor_loss + cfg.action_reg * (b.mask[..., None] * logits ** 2).sum() / live
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.grad_clip)
        self.actor_opt.step()

        soft_update(self.actor_target, self.actor, cfg.tau)
        for c, t in self.critic_pairs:
            soft_update(t, c, cfg.tau)
        return stats | {"actor_loss": float(actor_loss.detach())}

    def _target(self, outs: list[Tensor], rewards: Tensor, discount: Tensor) -> Tensor:
        """The TD target from the target critics' outputs: values y (B, n_def), the
        smaller of the twins'; or, distributional, the projected target distribution
        (B, n_def, atoms) of the twin whose mean is the smaller."""
        if self.support is None:
            q = outs[0] if len(outs) == 1 else torch.minimum(*outs)
            return rewards + discount * q
        probs = [torch.softmax(o, -1) for o in outs]
        if len(probs) == 2:
            first = (probs[0] @ self.support <= probs[1] @ self.support)[..., None]
            p = torch.where(first, probs[0], probs[1])
        else:
            p = probs[0]
        return project(p, rewards, discount, self.support)

    def _critic_loss(self, q: Tensor, target: Tensor, mask: Tensor) -> Tensor:
        """Summed over live (row, defender) pairs: squared error, or cross-entropy."""
        if self.support is None:
            return (mask * (q - target) ** 2).sum()
        return -(mask * (target * torch.log_softmax(q, -1)).sum(-1)).sum()

    # ------------------------------------------------------------------ checkpoints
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


def project(probs: Tensor, rewards: Tensor, discount: Tensor, support: Tensor) -> Tensor:
    """C51's projection: the distribution of r + discount * Z, Z ~ ``probs`` (..., atoms) on
    ``support`` (atoms,), clipped to the support's ends and split between the two nearest
    atoms in proportion to closeness. ``rewards`` and ``discount`` are (...)."""
    v_min, v_max, n = float(support[0]), float(support[-1]), support.shape[0]
    dz = (v_max - v_min) / (n - 1)
    tz = (rewards[..., None] + discount[..., None] * support).clamp(v_min, v_max)
    pos = (tz - v_min) / dz  # fractional atom index
    lo = pos.floor().clamp(0, n - 1)
    hi = (lo + 1).clamp(max=n - 1)
    w_hi = pos - lo  # 0 where tz sits on an atom (then all mass to lo)
    out = torch.zeros_like(probs)
    out.scatter_add_(-1, lo.long(), probs * (1 - w_hi))
    out.scatter_add_(-1, hi.long(), probs * w_hi)
    return out
