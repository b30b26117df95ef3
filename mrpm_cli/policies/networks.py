"""Actor and critic networks as stacked weights, evaluated in one batched pass (SPEC §4).

A *team* is the n_def actors of one defender team; a *population* is P teams. Every
actor is the same MLP shape ``obs_dim -> width -> ... -> 5`` with ``net.layers`` dense
layers, ReLU between them and a sigmoid on the 5 outputs (up, down, left, right, stop),
so all P * n_def actors are one stack of weight matrices and the whole population runs
as ``torch.baddbmm`` over that stack: no Python loop over teams or agents.

Measured on this project's 2-core CPU, 1 thread (B = 4096 episodes, P = 10, n_def = 3,
obs_dim = 80, width 64, 5 layers; interleaved runs, min / median of 8): ``baddbmm`` over
the (P*n_def) stack 108 / 123 ms, ``torch.func.functional_call`` + ``vmap`` over
``stack_module_state`` 131 / 155 ms, a 4-d ``einsum`` 114 / 142 ms; so ``baddbmm``.

Weights are stored as ``(M, in, out)`` (``x @ W``, the transpose of ``nn.Linear``'s
``(out, in)``) and biases as ``(M, out)``. Initialisation is ``nn.Linear``'s default:
weights and biases uniform in ±1/sqrt(fan_in), drawn from an explicit generator.

Flat parameter vectors (for DE, Eqs. 6-8) are *agent-major*: a team's vector is the
concatenation of its n_def agent vectors, and an agent vector is, layer by layer, the
weight matrix (row-major ``(in, out)``) then the bias. So one slot's actor is the
contiguous block ``[slot * d_agent, (slot + 1) * d_agent)`` of the team vector, and
``flat().view(P, n_def, d_agent)`` indexes teams and slots directly.
"""

from __future__ import annotations

import copy
import math
from typing import Callable

import torch
from torch import nn

from ..config import NetConfig, SceneConfig
from .features import ObservationFeatures
from .prior import PRIOR_INIT_SCALE

__all__ = ["ACT_DIM", "Critics", "StackedMLP", "TeamActors", "compose_flat", "make_target",
           "own_action_inputs", "population_policy", "soft_update", "team_policy"]

ACT_DIM = 5  # (up, down, left, right, stop), SPEC §1

Tensor = torch.Tensor
DeviceLike = torch.device | str | None


def _active_features(features: ObservationFeatures | None, obs_dim: int
                     ) -> ObservationFeatures | None:
    """``features`` checked against ``obs_dim``; None when there are none or they are the
    identity, so that networks skip them."""
    if features is not None and features.obs_dim != obs_dim:
        raise ValueError(f"features expect obs_dim {features.obs_dim}, not {obs_dim}")
    return None if features is None or features.is_identity else features


class StackedMLP(nn.Module):
    """M independent MLPs of one shape, run together: (M, B, in) -> (M, B, out).

    Parameters ``w{l}`` (M, d_l, d_{l+1}) and ``b{l}`` (M, d_{l+1}) for l = 0..layers-1,
    hidden widths ``width``, ReLU between layers, ``out_act`` ("sigmoid" or "none") at the
    end. ``generator`` (on ``device``, or on CPU: draws then move) makes init reproducible.
    ``in_transform``, if given, is a parameter-free module applied to every input first
    (``features.py``); its ``out_dim`` is the first layer's width, ``in_dim`` stays the
    raw input's.
    """

    def __init__(self, n_models: int, in_dim: int, width: int, out_dim: int, layers: int,
                 out_act: str = "none", device: DeviceLike = None,
                 dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 in_transform: nn.Module | None = None) -> None:
        super().__init__()
        if layers < 1:
            raise ValueError("a StackedMLP needs at least one layer")
        if out_act not in ("sigmoid", "none"):
            raise ValueError(f"out_act must be 'sigmoid' or 'none', not {out_act!r}")
        self.n_models, self.in_dim, self.out_dim, self.layers = n_models, in_dim, out_dim, layers
        self.out_act = out_act
        first = in_dim if in_transform is None else in_transform.out_dim
        self.dims = [first] + [width] * (layers - 1) + [out_dim]
        for l in range(layers):
            fan_in, fan_out = self.dims[l], self.dims[l + 1]
            self.register_parameter(f"w{l}", nn.Parameter(
                torch.empty(n_models, fan_in, fan_out, device=device, dtype=dtype)))
            self.register_parameter(f"b{l}", nn.Parameter(
                torch.empty(n_models, fan_out, device=device, dtype=dtype)))
        self.reset_parameters(generator)
        self.in_transform = in_transform

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """nn.Linear's default init: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for W and b."""
        for l in range(self.layers):
            bound = 1.0 / math.sqrt(self.dims[l])
            for p in (self.weight(l), self.bias(l)):
                gdev = generator.device if generator is not None else p.device
                u = torch.rand(p.shape, generator=generator, device=gdev, dtype=p.dtype)
                p.copy_((u * 2 - 1) * bound)

    def weight(self, l: int) -> Tensor:
        return getattr(self, f"w{l}")

    def bias(self, l: int) -> Tensor:
        return getattr(self, f"b{l}")

    def ordered_parameters(self) -> list[Tensor]:
        """w0, b0, w1, b1, ...: the order of the flat layout."""
        return [t for l in range(self.layers) for t in (self.weight(l), self.bias(l))]

    @property
    def params_per_model(self) -> int:
        return sum(self.dims[l] * self.dims[l + 1] + self.dims[l + 1] for l in range(self.layers))

    def forward(self, x: Tensor, models: slice | None = None, logits: bool = False,
                transformed: bool = False) -> Tensor:
        """(M', B, in) -> (M', B, out), M' the models selected by ``models`` (all if None);
        ``logits`` skips the output activation; ``transformed`` says ``x`` already went
        through ``in_transform``."""
        sel = models if models is not None else slice(None)
        h = x if transformed or self.in_transform is None else self.in_transform(x)
        for l in range(self.layers):
            h = torch.baddbmm(self.bias(l)[sel].unsqueeze(1), h, self.weight(l)[sel])
            if l < self.layers - 1:
                h = h.relu_()  # in place: baddbmm does not need its output for backward
        return torch.sigmoid(h) if self.out_act == "sigmoid" and not logits else h

    # ---------------------------------------------------------------- flat vectors
    def flat_models(self) -> Tensor:
        """(M, params_per_model) copy of every model's parameters, layout w0, b0, w1, ..."""
        return torch.cat([p.detach().reshape(self.n_models, -1)
                          for p in self.ordered_parameters()], dim=1)

    @torch.no_grad()
    def load_flat_models(self, x: Tensor, models: Tensor | slice | None = None) -> None:
        """Write (M', params_per_model) rows into the models ``models`` (all if None)."""
        sel = models if models is not None else slice(None)
        offset = 0
        for p in self.ordered_parameters():
            size = p[0].numel()
            p[sel] = x[:, offset:offset + size].reshape((-1,) + p.shape[1:]).to(p.dtype)
            offset += size
        if offset != x.shape[1]:
            raise ValueError(f"flat rows have {x.shape[1]} values, models need {offset}")


class TeamActors(nn.Module):
    """The actors of P teams × n_def defenders, stacked: obs (P, B, n_def, obs_dim) ->
    actions (P, B, n_def, 5) in (0, 1), team p's slot i answered by actor (p, i).

    ``flat()`` / ``load_flat()`` convert all teams to and from (P, D) vectors, D =
    ``dim`` = n_def * ``agent_dim`` (agent-major, see the module docstring). One team:
    ``get_team`` / ``set_team`` (D,); one actor: ``get_slot`` / ``set_slot`` (agent_dim,);
    ``compose(idx)`` builds teams whose slot i is the actor of team ``idx[..., i]``.
    A single team for MADDPG (x_PG) is ``TeamActors(1, ...)``; it trains by autograd.
    """

    def __init__(self, n_teams: int, n_def: int, obs_dim: int, layers: int, width: int,
                 device: DeviceLike = None, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 features: ObservationFeatures | None = None) -> None:
        super().__init__()
        self.n_teams, self.n_def, self.obs_dim = n_teams, n_def, obs_dim
        self.mlp = StackedMLP(n_teams * n_def, obs_dim, width, ACT_DIM, layers, "sigmoid",
                              device=device, dtype=dtype, generator=generator,
                              in_transform=_active_features(features, obs_dim))

    @classmethod
    def from_config(cls, n_teams: int, scene: SceneConfig, net: NetConfig,
                    device: DeviceLike = None, generator: torch.Generator | None = None) -> "TeamActors":
        """From a ``SceneConfig`` (n_def, obs_dim) and a ``NetConfig`` (layers, actor_width);
        under a ``net.prior`` the last layer starts ``PRIOR_INIT_SCALE`` times as large."""
        actors = cls(n_teams, scene.n_def, scene.obs_dim, net.layers, net.actor_width,
                     device=device, generator=generator,
                     features=ObservationFeatures.from_config(scene, net, device))
        if net.prior != "none":
            with torch.no_grad():
                last = actors.mlp.layers - 1
                actors.mlp.weight(last).mul_(PRIOR_INIT_SCALE)
                actors.mlp.bias(last).mul_(PRIOR_INIT_SCALE)
        return actors

    @property
    def agent_dim(self) -> int:
        """Parameters of one actor."""
        return self.mlp.params_per_model

    @property
    def dim(self) -> int:
        """D: parameters of one team (its n_def actors)."""
        return self.n_def * self.agent_dim

    @property
    def device(self) -> torch.device:
        return self.mlp.w0.device

    @property
    def features(self) -> ObservationFeatures | None:
        """The actors' input transform (``features.py``), None for the raw observation."""
        return self.mlp.in_transform

    def forward(self, obs: Tensor) -> Tensor:
        """obs (P, B, n_def, obs_dim) -> actions (P, B, n_def, 5)."""
        P, n = self.n_teams, self.n_def
        if obs.dim() != 4 or obs.shape[0] != P or obs.shape[2] != n or obs.shape[3] != self.obs_dim:
            raise ValueError(f"obs must be (P={P}, B, n_def={n}, obs_dim={self.obs_dim}), "
                             f"got {tuple(obs.shape)}")
        B, f = obs.shape[1], self.features
        frame = None if f is None else f.frame(obs)  # once, for the inputs and the outputs
        x = obs if f is None else f(obs, frame)
        x = x.permute(0, 2, 1, 3).reshape(P * n, B, x.shape[-1])  # (P*n_def, B, in)
        a = self.mlp(x, transformed=True).reshape(P, n, B, ACT_DIM).permute(0, 2, 1, 3)
        return a if f is None else f.actions_to_world(a, frame)  # (P, B, n_def, 5)

    def forward_team(self, obs: Tensor, team: int, logits: bool = False,
                     transformed: bool = False, frame: Tensor | None = None) -> Tensor:
        """One team only: obs (B, n_def, obs_dim) -> world-frame actions (B, n_def, 5)
        (with ``logits``: the pre-sigmoid outputs, in the actor's own frame).
        ``transformed``: ``obs`` is already ``features(obs)`` (B, n_def, features.out_dim),
        e.g. computed once per update; with an ego frame ``frame`` = ``features.frame`` of
        the raw observation must come with it."""
        n, f = self.n_def, self.features
        width = self.mlp.dims[0] if transformed else self.obs_dim
        if obs.dim() != 3 or obs.shape[1] != n or obs.shape[2] != width:
            raise ValueError(f"obs must be (B, n_def={n}, {width}), got {tuple(obs.shape)}")
        if not 0 <= team < self.n_teams:
            raise IndexError(f"team {team} out of range for {self.n_teams} teams")
        if not transformed and f is not None:
            frame = f.frame(obs)  # once, for the inputs and the outputs
            obs = f(obs, frame)
        elif transformed and f is not None and f.ego_frame and frame is None and not logits:
            raise ValueError("an ego-frame actor on transformed inputs needs their frame")
        x = obs.transpose(0, 1).contiguous()  # (n_def, B, in)
        a = self.mlp(x, slice(team * n, (team + 1) * n), logits,
                     transformed=True).transpose(0, 1)  # (B, n_def, 5)
        return a if logits or f is None else f.actions_to_world(a, frame)

    # ---------------------------------------------------------------- flat vectors (DE)
    def flat(self) -> Tensor:
        """(P, D) detached copy of every team's parameters."""
        return self.mlp.flat_models().reshape(self.n_teams, self.dim)

    def load_flat(self, x: Tensor) -> None:
        """Set every team from (P, D) vectors (e.g. DE's next population)."""
        if x.shape != (self.n_teams, self.dim):
            raise ValueError(f"expected ({self.n_teams}, {self.dim}), got {tuple(x.shape)}")
        self.mlp.load_flat_models(x.reshape(self.n_teams * self.n_def, self.agent_dim))

    def get_team(self, team: int) -> Tensor:
        """(D,) copy of one team."""
        return self.flat()[team]

    def set_team(self, team: int, x: Tensor) -> None:
        """Overwrite one team with a (D,) vector."""
        n = self.n_def
        self.mlp.load_flat_models(x.reshape(n, self.agent_dim), slice(team * n, (team + 1) * n))

    def get_slot(self, team: int, slot: int) -> Tensor:
        """(agent_dim,) copy of the actor in ``slot`` of ``team``."""
        return self.mlp.flat_models()[team * self.n_def + slot]

    def set_slot(self, team: int, slot: int, x: Tensor) -> None:
        """Overwrite one actor with an (agent_dim,) vector."""
        m = team * self.n_def + slot
        self.mlp.load_flat_models(x.reshape(1, self.agent_dim), slice(m, m + 1))

    def compose(self, team_per_slot: Tensor) -> Tensor:
        """Teams made of other teams' actors: slot i of the result is slot i of team
        ``team_per_slot[..., i]``. (n_def,) -> (D,), or (K, n_def) -> (K, D).
        Elite selection's x_e (SPEC §4 step 5) is ``compose(best team per slot)``."""
        return compose_flat(self.flat(), self.n_def, team_per_slot)


def compose_flat(pop: Tensor, n_def: int, team_per_slot: Tensor) -> Tensor:
    """``TeamActors.compose`` on flat (P, D) agent-major vectors, without a module."""
    P, D = pop.shape
    per_agent = pop.reshape(P, n_def, D // n_def)  # (P, n_def, agent_dim)
    idx = torch.as_tensor(team_per_slot, device=pop.device, dtype=torch.long)
    if idx.shape[-1] != n_def:
        raise ValueError(f"team_per_slot must end in n_def={n_def}, got {tuple(idx.shape)}")
    slots = torch.arange(n_def, device=pop.device).expand_as(idx)
    return per_agent[idx, slots].reshape(*idx.shape[:-1], D)


class Critics(nn.Module):
    """The n_def centralised MADDPG critics (Eq. 10), stacked.

    Critic i maps the joint input [all observations (n_def*obs_dim), all actions
    (n_def*5)] to Q_i through ``layers`` dense layers (ReLU, linear output); each
    observation passes through the input ``features`` (``features.py``) first.
    ``forward(obs, actions)`` -> (B, n_def), column i = Q_i. ``obs`` is (B, n_def, obs_dim)
    shared by all critics; ``actions`` is (B, n_def, 5) shared, or (n_def, B, n_def, 5)
    with ``actions[i]`` the joint action critic i sees (the actor update of Eq. 9 puts
    agent i's fresh action into critic i's input, the other agents' from the buffer).
    """

    def __init__(self, n_def: int, obs_dim: int, layers: int, width: int,
                 device: DeviceLike = None, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 features: ObservationFeatures | None = None) -> None:
        super().__init__()
        self.n_def, self.obs_dim = n_def, obs_dim
        self.in_dim = n_def * (obs_dim + ACT_DIM)
        # the observations go through the features once, before the n_def critics share them
        self.features = _active_features(features, obs_dim)
        feat_dim = obs_dim if self.features is None else self.features.out_dim
        self.mlp = StackedMLP(n_def, n_def * (feat_dim + ACT_DIM), width, 1, layers, "none",
                              device=device, dtype=dtype, generator=generator)

    @classmethod
    def from_config(cls, scene: SceneConfig, net: NetConfig, device: DeviceLike = None,
                    generator: torch.Generator | None = None) -> "Critics":
        return cls(scene.n_def, scene.obs_dim, net.layers, net.critic_width,
                   device=device, generator=generator,
                   features=ObservationFeatures.from_config(scene, net, device))

    def forward(self, obs: Tensor, actions: Tensor, transformed: bool = False,
                frame: Tensor | None = None, ego_actions: bool = False) -> Tensor:
        """``transformed``: ``obs`` is already ``features(obs)`` (B, n_def, out_dim); with an
        ego frame ``frame`` = ``features.frame`` of the raw observation comes with it.
        ``actions`` are world-frame; with an ego frame each defender's is turned into its
        own frame (``ego_actions``: the caller did that already)."""
        n = self.n_def
        width = self.mlp.dims[0] // n - ACT_DIM if transformed else self.obs_dim
        if obs.dim() != 3 or obs.shape[1:] != (n, width):
            raise ValueError(f"obs must be (B, {n}, {width}), got {tuple(obs.shape)}")
        B = obs.shape[0]
        f = self.features
        if not transformed and f is not None:
            frame = f.frame(obs)  # once, for the observations and the actions
            obs = f(obs, frame)
        elif f is not None and f.ego_frame and frame is None:
            raise ValueError("ego-frame critics on transformed inputs need their frame")
        if frame is not None and not ego_actions:
            actions = f.actions_to_ego(actions, frame if actions.dim() == 3
                                       else frame.unsqueeze(0))
        o = obs.reshape(1, B, -1).expand(n, B, obs.shape[1] * obs.shape[2])
        if actions.shape == (B, n, ACT_DIM):
            a = actions.reshape(1, B, n * ACT_DIM).expand(n, B, n * ACT_DIM)
        elif actions.shape == (n, B, n, ACT_DIM):
            a = actions.reshape(n, B, n * ACT_DIM)
        else:
            raise ValueError(f"actions must be (B, {n}, 5) or ({n}, B, {n}, 5), "
                             f"got {tuple(actions.shape)}")
        q = self.mlp(torch.cat([o, a], dim=-1))  # (n_def, B, 1)
        return q.squeeze(-1).transpose(0, 1)


def own_action_inputs(buffer_actions: Tensor, fresh_actions: Tensor) -> Tensor:
    """Per-critic joint actions for the actor update (Eq. 9): (B, n_def, 5) each ->
    (n_def, B, n_def, 5), entry i = buffer actions with agent i's replaced by its fresh one."""
    n = buffer_actions.shape[1]
    eye = torch.eye(n, dtype=torch.bool, device=buffer_actions.device)  # (critic, agent)
    return torch.where(eye[:, None, :, None], fresh_actions.unsqueeze(0),
                       buffer_actions.unsqueeze(0))


def make_target(module: nn.Module) -> nn.Module:
    """A frozen copy of ``module`` for target networks (no gradients)."""
    target = copy.deepcopy(module)
    for p in target.parameters():
        p.requires_grad_(False)
    return target


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """theta' <- tau * theta + (1 - tau) * theta' for every parameter (MADDPG, Eq. 10)."""
    targets, sources = list(target.parameters()), list(source.parameters())
    if len(targets) != len(sources):
        raise ValueError("target and source have different parameter lists")
    torch._foreach_lerp_(targets, sources, tau)  # one fused call instead of one per tensor


def team_policy(actors: TeamActors, team_index: int) -> Callable[[object, Tensor], Tensor]:
    """Team ``team_index`` of ``actors`` as a scene policy: ``policy(state, obs)`` with obs
    (B, n_def, obs_dim) -> actions (B, n_def, 5), deterministic, no gradients. The state
    argument is ignored (actors see only their observations). Reads the live weights, so
    it follows later updates of ``actors``."""

    def policy(state: object, obs: Tensor) -> Tensor:
        with torch.no_grad():
            return actors.forward_team(obs, team_index)

    return policy


def population_policy(actors: TeamActors) -> Callable[[object, Tensor], Tensor]:
    """All P teams as one scene policy over P*B episodes, team-major (episodes
    [p*B, (p+1)*B) are team p's): obs (P*B, n_def, obs_dim) -> actions (P*B, n_def, 5),
    deterministic, no gradients."""

    def policy(state: object, obs: Tensor) -> Tensor:
        PB, n, d = obs.shape
        if PB % actors.n_teams:
            raise ValueError(f"{PB} episodes do not split into {actors.n_teams} teams")
        with torch.no_grad():
            a = actors(obs.reshape(actors.n_teams, PB // actors.n_teams, n, d))
        return a.reshape(PB, n, ACT_DIM)

    return policy
