"""MAPPO and IPPO (not in the paper): clipped-surrogate PPO (Schulman et al. 2017) for the
defender team, as MAPPO (Yu et al. 2022) runs it on many parallel episodes.

- **Actor.** Per defender a Gaussian on the five pre-sigmoid action values: its mean is
  the same network as an MRPM actor's logits (``policies/networks.py``), its log std one
  learned value per action value; the sample u is played as sigmoid(u) (in the actor's
  own frame, as MRPM's actors), so the noise-free team, sigmoid(mean), is an ordinary
  ``TeamActors`` team (``team_flat``): tests, ``best_team.pt`` and ``mrpm evaluate`` treat
  it like any other learner's. With ``ppo.share_actor`` one network serves every defender
  and is told its slot by a one-hot index appended to its own inputs; exported, that index
  becomes each slot's first-layer bias, which is the same function.
- **Plan-level actors** (``net.action: plan``, ``policies/plan.py``). Per defender a
  categorical distribution over the (intruder, mode) classes: the logits of a plan-level
  ``TeamActors`` team (one network per defender, as DAgger trains it), the classes of
  intruders that do not run masked out; the sample is flown by its mode's controller, the
  noise-free team is the argmax (the team itself). Its entropy is the masked
  distribution's, meaned over live defenders.
- **Critics.** One value per defender: MAPPO's reads every defender's network inputs
  (all of them concatenated), IPPO's its own. In MRPE every defender observes the whole
  scene, so the centralised critic's extra information is the other defenders' own views.
  MAPPO needs the MLP encoder (``Config.validate`` refuses it with the entity encoder, whose
  critic reads one defender's tokens: IPPO's). With ``ppo.value_norm`` the
  critics learn returns standardised by running statistics (MAPPO's ValueNorm).
- **Loss** per minibatch, averaged over live (row, defender) pairs: the clipped surrogate
  on normalised advantages, ``value_coef`` times the (optionally clipped) squared value
  error, minus ``entropy_coef`` times the policy's entropy, plus ``bc`` times the
  cross-entropy from the starting team's distribution (a behaviour-cloning term toward the
  team ``ppo.init_from`` started from; its weight decays, ``methods/ppo.py``); one Adam step
  with the gradient norm clipped. While the actor is frozen (``ppo.critic_warmup``) the
  loss is the value term alone.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from ..config import NetConfig, PPOConfig, SceneConfig
from ..policies.features import ObservationFeatures
from ..policies.networks import ACT_DIM, StackedEntityNet, StackedMLP, TeamActors
from ..policies.plan import PlanCommands
from .curriculum import resized_adam, slot_index, take_slots

LOG_2PI_E = math.log(2 * math.pi * math.e)


def _network(models: int, f: ObservationFeatures, net: NetConfig, width: int, out_dim: int,
             own_extra: int, out_act: str, generator, device, in_dim: int | None = None
             ) -> StackedMLP | StackedEntityNet:
    """The shape of an MRPM actor (``TeamActors``), with ``own_extra`` more own inputs."""
    kw = dict(device=device, generator=generator, layer_norm=net.layer_norm)
    if net.encoder == "entity":
        return StackedEntityNet(models, f.own_dim + own_extra, f.int_dim, f.mate_dim,
                                net.embed_width, width, out_dim, net.layers, out_act, **kw,
                                pairs=f.mate_times)
    return StackedMLP(models, (in_dim or f.out_dim) + own_extra, width, out_dim, net.layers,
                      out_act, **kw)


class _SlotNet(nn.Module):
    """A stacked network over the defender slots: inputs (B, n_def, F) -> (B, n_def, out).
    Separate: one model per slot; shared: one model, a one-hot slot index appended to
    each defender's own inputs."""

    def __init__(self, n_def: int, shared: bool, features: ObservationFeatures,
                 entity: bool, network: StackedMLP | StackedEntityNet):
        super().__init__()
        self.n_def, self.shared, self.entity, self.features = n_def, shared, entity, features
        self.net = network
        self.register_buffer("_eye", torch.eye(n_def, device=self.head.weight(0).device),
                             persistent=False)

    @property
    def head(self) -> StackedMLP:
        """The MLP whose first layer reads the own inputs (and the slot index)."""
        return self.net.head if self.entity else self.net

    @property
    def slot_rows(self) -> int:
        """Where a shared network's one-hot slot index begins in its first layer's rows."""
        return self.features.own_dim if self.entity else self.head.weight(0).shape[1] - self.n_def

    def slot_maps(self, n_new: int) -> dict:
        """Parameter name -> how it becomes the parameter for n_new slots (curriculum.py):
        separate models, slot k's takes model k mod n_def; a shared one keeps its weights
        and slot k's one-hot row becomes that of slot k mod n_def."""
        idx = slot_index(self.n_def, n_new)
        if not self.shared:
            return {name: lambda t: take_slots(t, idx) for name, _ in self.named_parameters()}
        first = "net.head.w0" if self.entity else "net.w0"
        at, n = self.slot_rows, self.n_def
        return {first: lambda t: take_slots(t, idx, axis=1, offset=at, size=n)}

    def forward(self, x: Tensor) -> Tensor:
        B, n = x.shape[:2]
        if self.entity:
            own, ints, int_run, mates, mate_run = self.features.tokens(x)  # (B, n, ...)
            edges = self.features.edges(x)
            if self.shared:
                own = torch.cat([own, self._eye.expand(B, n, n)], -1)
            if self.shared:  # one model over B * n rows
                flat = lambda t: t.reshape(1, B * n, *t.shape[2:])  # noqa: E731
            else:  # slot-major: model i on its B rows
                flat = lambda t: t.transpose(0, 1)  # noqa: E731
            out = self.net(flat(own), flat(ints), flat(int_run), flat(mates), flat(mate_run),
                           logits=True, edges=None if edges is None else flat(edges))
        elif self.shared:
            h = torch.cat([x, self._eye.expand(B, n, n)], -1).reshape(1, B * n, -1)
            out = self.net(h, logits=True)
        else:
            out = self.net(x.transpose(0, 1), logits=True)
        return out.reshape(B, n, -1) if self.shared else out.transpose(0, 1)


class PPOActor(nn.Module):
    """The defenders' Gaussian policies on pre-sigmoid action values (module docstring)."""

    def __init__(self, scene: SceneConfig, net: NetConfig, cfg: PPOConfig,
                 features: ObservationFeatures, device, generator):
        super().__init__()
        self.scene, self.netcfg, self.features = scene, net, features
        n, shared = scene.n_def, cfg.share_actor
        entity = net.encoder == "entity"
        models = 1 if shared else n
        self.mean = _SlotNet(n, shared, features, entity,
                             _network(models, features, net, net.actor_width, ACT_DIM,
                                      n if shared else 0, "sigmoid", generator, device))
        self.log_std = nn.Parameter(torch.full((models, ACT_DIM), float(cfg.init_log_std),
                                               device=device))

    def std(self) -> Tensor:
        """(1 or n_def, 5) standard deviations, broadcasting over (B, n_def, 5)."""
        return self.log_std.exp()

    def log_prob(self, mean: Tensor, u: Tensor) -> Tensor:
        """log pi(u) summed over the five values: (B, n_def)."""
        z = (u - mean) / self.std()
        return (-0.5 * z ** 2 - self.log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    def entropy(self) -> Tensor:
        """Entropy of each defender's Gaussian, (1 or n_def,)."""
        return (self.log_std + 0.5 * LOG_2PI_E).sum(-1)

    def sample(self, x: Tensor, generator: torch.Generator) -> Tensor:
        """Pre-sigmoid samples u (B, n_def, 5) on inputs x (B, n_def, F)."""
        with torch.no_grad():
            mean = self.mean(x)
            eps = torch.randn(mean.shape, generator=generator, device=generator.device)
            return mean + self.std() * eps.to(mean.device)

    @torch.no_grad()
    def team_flat(self) -> Tensor:
        """The noise-free team sigmoid(mean) as a ``TeamActors`` team vector (D,)."""
        team = TeamActors.from_config(1, self.scene, self.netcfg, self.log_std.device,
                                      features=self.features)
        target, source = team.net.ordered_parameters(), self.mean.net.ordered_parameters()
        n = self.scene.n_def
        first = self.mean.head.weight(0)  # the slot rows of a shared actor fold into the bias
        folded_w = folded_b = None
        if self.mean.shared:
            at = self.mean.slot_rows
            keep = [r for r in range(first.shape[1]) if not at <= r < at + n]
            folded_w = first[0, keep]
            folded_b = self.mean.head.bias(0)[0] + first[0, at:at + n]  # (n, width)
        for dst, src in zip(target, source):
            if src is first and folded_w is not None:
                dst.copy_(folded_w.expand_as(dst))
            elif folded_b is not None and src is self.mean.head.bias(0):
                dst.copy_(folded_b)
            else:
                dst.copy_(src.expand_as(dst))
        return team.flat()[0]


class PlanActor(nn.Module):
    """Categorical policies over plan-level classes (module docstring), with the Gaussian
    actor's interface: ``mean`` gives the masked logits (the masked classes at -1e9, so
    every row is a distribution), ``sample`` class indices (B, n_def)."""

    MASKED = -1e9

    def __init__(self, scene: SceneConfig, net: NetConfig, features: ObservationFeatures,
                 plan: PlanCommands, device, generator):
        super().__init__()
        self.plan = plan
        self.team = TeamActors.from_config(1, scene, net, device, generator, features, plan=plan)

    def mean(self, x: Tensor) -> Tensor:
        """Inputs (N, n_def, F) -> masked logits (N, n_def, n_classes)."""
        logits = self.team.logits(x[None])[0]
        return self.plan.masked(logits, x).clamp(min=self.MASKED)

    def log_prob(self, logits: Tensor, k: Tensor) -> Tensor:
        """log pi(k) per defender: (N, n_def)."""
        return torch.log_softmax(logits, -1).gather(-1, k[..., None])[..., 0]

    def entropies(self, logits: Tensor) -> Tensor:
        """Each defender's entropy (N, n_def); the masked classes add 0 (p = 0 exactly at
        -1e9, with finite gradients, unlike entr's at 0)."""
        logp = torch.log_softmax(logits, -1)
        return -(logp.exp() * logp).sum(-1)

    def sample(self, x: Tensor, generator: torch.Generator) -> Tensor:
        """Class indices (B, n_def) drawn on inputs x (B, n_def, F)."""
        with torch.no_grad():
            return self.draw(self.mean(x), generator)

    @staticmethod
    def draw(logits: Tensor, generator: torch.Generator) -> Tensor:
        """Class indices drawn from masked logits (Gumbel-max)."""
        u = torch.rand(logits.shape, generator=generator, device=generator.device)
        gumbel = -torch.log(-torch.log(u.to(logits.device).clamp(min=1e-20)))
        return (logits + gumbel).argmax(-1)

    @torch.no_grad()
    def team_flat(self) -> Tensor:
        """The noise-free team (the argmax choice): the team vector (D,)."""
        return self.team.flat()[0]


class PPOCritic(nn.Module):
    """One value per defender (module docstring): inputs (B, n_def, F) -> (B, n_def)."""

    def __init__(self, scene: SceneConfig, net: NetConfig, cfg: PPOConfig, central: bool,
                 features: ObservationFeatures, device, generator):
        super().__init__()
        n, shared = scene.n_def, cfg.share_actor
        entity = net.encoder == "entity"
        if central and entity:
            raise ValueError("a centralised critic needs the MLP encoder (Config.validate)")
        self.central = central
        in_dim = n * features.out_dim if self.central else None
        self.value = _SlotNet(n, shared, features, entity,
                              _network(1 if shared else n, features, net, net.critic_width, 1,
                                       n if shared else 0, "none", generator, device, in_dim))

    def forward(self, x: Tensor) -> Tensor:
        if self.central:  # every defender's critic reads all inputs, its own first
            B, n, F = x.shape
            order = (torch.arange(n, device=x.device)[:, None] + torch.arange(n, device=x.device)) % n
            x = x[:, order].reshape(B, n, n * F)
        return self.value(x)[..., 0]


class RunningNorm(nn.Module):
    """Running mean and variance of returns (all samples so far, merged batch by batch)."""

    def __init__(self, device):
        super().__init__()
        self.register_buffer("count", torch.zeros((), dtype=torch.float64, device=device))
        self.register_buffer("mean", torch.zeros((), dtype=torch.float64, device=device))
        self.register_buffer("var", torch.ones((), dtype=torch.float64, device=device))

    @torch.no_grad()
    def update(self, values: Tensor) -> None:
        v = values.double()
        n, m, s = v.numel(), v.mean(), v.var(unbiased=False)
        total = self.count + n
        delta = m - self.mean
        self.var.copy_((self.var * self.count + s * n + delta ** 2 * self.count * n / total) / total)
        self.mean.add_(delta * n / total)
        self.count.copy_(total)

    def normalize(self, x: Tensor) -> Tensor:
        return (x - self.mean.float()) / self.std()

    def denormalize(self, x: Tensor) -> Tensor:
        return x * self.std() + self.mean.float()

    def std(self) -> Tensor:
        return self.var.clamp(min=1e-8).sqrt().float()


def clipped_surrogate(logp: Tensor, logp_old: Tensor, adv: Tensor, clip: float) -> Tensor:
    """PPO's objective per sample (to be maximised): min(rho A, clip(rho, 1 -+ eps) A)."""
    ratio = (logp - logp_old).exp()
    return torch.minimum(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv)


class PPO:
    """The actor, the critics, their optimiser and the value statistics of a MAPPO or
    IPPO run; ``update`` runs one iteration's epochs of minibatch steps."""

    def __init__(self, scene: SceneConfig, net: NetConfig, cfg: PPOConfig, central: bool,
                 features: ObservationFeatures, device, generator,
                 plan: PlanCommands | None = None):
        """``plan``: the plan-level commands of ``net.action: plan`` (a ``PlanActor``)."""
        self.cfg = cfg
        self.actor = (PPOActor(scene, net, cfg, features, device, generator) if plan is None
                      else PlanActor(scene, net, features, plan, device, generator))
        self.critic = PPOCritic(scene, net, cfg, central, features, device, generator)
        self.norm = RunningNorm(device)
        self.params = list(self.actor.parameters()) + list(self.critic.parameters())
        self.opt = torch.optim.Adam(self.params, lr=cfg.lr, eps=1e-5)

    def resized(self, scene: SceneConfig, net: NetConfig,
                features: ObservationFeatures) -> "PPO":
        """This PPO for another case's team sizes (entity encoder, ``curriculum.py``):
        actor, critics and their Adam moments slot by slot (``_SlotNet.slot_maps``), the
        log std likewise when each defender has its own, the value statistics as they are."""
        n_new = scene.n_def
        new = PPO(scene, net, self.cfg, self.critic.central, features,
                  self.norm.mean.device, torch.Generator())
        maps = {f"actor.mean.{k}": f for k, f in self.actor.mean.slot_maps(n_new).items()}
        maps |= {f"critic.value.{k}": f for k, f in self.critic.value.slot_maps(n_new).items()}
        if not self.actor.mean.shared:
            idx = slot_index(self.actor.scene.n_def, n_new)
            maps["actor.log_std"] = lambda t: take_slots(t, idx)
        state = self.state_dict()
        for part in ("actor", "critic"):
            state[part] = {k: maps[f"{part}.{k}"](v) if f"{part}.{k}" in maps else v
                           for k, v in state[part].items()}
        names = [f"actor.{k}" for k, _ in self.actor.named_parameters()] + [
            f"critic.{k}" for k, _ in self.critic.named_parameters()]
        state["opt"] = resized_adam(state["opt"], [maps.get(k) for k in names])
        new.load_state_dict(state)
        return new

    def values(self, x: Tensor) -> Tensor:
        """V (…, n_def) in return units on inputs (…, n_def, F), no gradients."""
        with torch.no_grad():
            flat = x.reshape(-1, *x.shape[-2:])
            v = self.critic(flat).reshape(x.shape[:-1])
        return self.norm.denormalize(v) if self.cfg.value_norm else v

    def update(self, batch: dict[str, Tensor], generator: torch.Generator, lr: float,
               bc: float = 0.0, actor_frozen: bool = False) -> tuple[dict[str, float], int]:
        """Epochs of minibatch steps over ``batch`` (rows: x, u, logp, adv, ret, value,
        mask, and with ``bc`` > 0 start_p, the starting team's class probabilities; each
        (N, n_def, ...)). ``bc``: the behaviour-cloning term's weight; ``actor_frozen``:
        the value term alone. Returns the mean losses and statistics, and the gradient
        steps taken."""
        cfg = self.cfg
        for group in self.opt.param_groups:
            group["lr"] = lr
        if cfg.value_norm:
            self.norm.update(batch["ret"][batch["mask"] > 0])
        N = batch["x"].shape[0]
        size = min(cfg.minibatch, N)
        sums: dict[str, float] = {}
        steps = 0
        for _ in range(cfg.epochs):
            order = torch.randperm(N, generator=generator, device=generator.device).to(
                batch["x"].device)
            kls = []
            for start in range(0, N - size + 1, size):  # whole minibatches only
                idx = order[start:start + size]
                stats = self._step({k: v[idx] for k, v in batch.items()}, bc, actor_frozen)
                steps += 1
                kls.append(stats["approx_kl"])
                for k, v in stats.items():
                    sums[k] = sums.get(k, 0.0) + v
            if cfg.target_kl > 0 and sum(kls) / len(kls) > cfg.target_kl:
                break
        return {k: v / max(steps, 1) for k, v in sums.items()}, steps

    def _step(self, b: dict[str, Tensor], bc: float = 0.0, actor_frozen: bool = False
              ) -> dict[str, float]:
        loss, stats = self.loss(b, bc, actor_frozen)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.params, self.cfg.grad_clip)
        self.opt.step()
        return stats

    def loss(self, b: dict[str, Tensor], bc: float = 0.0, actor_frozen: bool = False
             ) -> tuple[Tensor, dict[str, float]]:
        """The minibatch loss (module docstring) and its parts."""
        cfg, mask = self.cfg, b["mask"]
        live = mask.sum().clamp(min=1.0)
        adv = b["adv"]
        mean_adv = (adv * mask).sum() / live
        std_adv = (((adv - mean_adv) ** 2 * mask).sum() / live).sqrt()
        adv = (adv - mean_adv) / (std_adv + 1e-8)
        mean = self.actor.mean(b["x"])
        logp = self.actor.log_prob(mean, b["u"])
        policy_loss = -(clipped_surrogate(logp, b["logp"], adv, cfg.clip) * mask).sum() / live
        v = self.critic(b["x"])
        ret, old = b["ret"], b["value"]
        if cfg.value_norm:
            ret, old = self.norm.normalize(ret), self.norm.normalize(old)
        err = (v - ret) ** 2
        if cfg.value_clip > 0:
            clipped = old + (v - old).clamp(-cfg.value_clip, cfg.value_clip)
            err = torch.maximum(err, (clipped - ret) ** 2)
        value_loss = 0.5 * (err * mask).sum() / live
        if isinstance(self.actor, PlanActor):
            entropy = (self.actor.entropies(mean) * mask).sum() / live
        else:
            entropy = self.actor.entropy().mean()
        cloning = torch.zeros(())
        if bc > 0:  # cross-entropy from the starting team's distribution
            logp_all = torch.log_softmax(mean, -1)
            cloning = -((b["start_p"] * logp_all).sum(-1) * mask).sum() / live
        if actor_frozen:
            loss = cfg.value_coef * value_loss
        else:
            loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
            if bc > 0:
                loss = loss + bc * cloning
        with torch.no_grad():
            log_ratio = logp - b["logp"]
            approx_kl = (((log_ratio.exp() - 1) - log_ratio) * mask).sum() / live
            clipped_frac = (((log_ratio.exp() - 1).abs() > cfg.clip).float() * mask).sum() / live
        return loss, {"actor_loss": float(policy_loss.detach()),
                      "critic_loss": float(value_loss.detach()),
                      "entropy": float(entropy.detach()), "approx_kl": float(approx_kl),
                      "bc_loss": float(cloning.detach()),
                      "clip_fraction": float(clipped_frac)}

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "norm": self.norm.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.norm.load_state_dict(state["norm"])
        self.opt.load_state_dict(state["opt"])
