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

With ``net.encoder: entity`` (not in the paper) an actor is an entity encoder instead:
one small MLP shared over the intruder tokens and one over the other defenders' tokens
(``features.tokens``), each pooled by a masked mean and max over the running ones, then
an MLP head on [own token, pooled intruders, pooled defenders]. Its size does not depend
on the team sizes, it sees the intruders as a set, and a team trained on one case plays
any other. Its weights are stacked the same way, so DE and elite selection see the same
flat vectors.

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
from .frames import clipped_command, rotate
from .teachers import learned_team_plays

__all__ = ["ACT_DIM", "Critics", "StackedEntityNet", "StackedMLP", "TeamActors", "compose_flat",
           "make_target", "own_action_inputs", "population_policy", "resize_teams",
           "soft_update", "team_policy"]

ACT_DIM = 5  # (up, down, left, right, stop), SPEC §1

Tensor = torch.Tensor
DeviceLike = torch.device | str | None


class _Stacked(nn.Module):
    """M models of one shape whose every parameter has M as its first axis; their flat
    (M, params_per_model) vectors follow ``ordered_parameters()``."""

    n_models: int

    def ordered_parameters(self) -> list[Tensor]:
        raise NotImplementedError

    @property
    def params_per_model(self) -> int:
        return sum(p[0].numel() for p in self.ordered_parameters())

    def flat_models(self) -> Tensor:
        """(M, params_per_model) copy of every model's parameters."""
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


class StackedMLP(_Stacked):
    """M independent MLPs of one shape, run together: (M, B, in) -> (M, B, out).

    Parameters ``w{l}`` (M, d_l, d_{l+1}) and ``b{l}`` (M, d_{l+1}) for l = 0..layers-1,
    hidden widths ``width``, ReLU between layers (after a LayerNorm without parameters with
    ``layer_norm``), ``out_act`` ("sigmoid", "relu" or "none") at the end. ``generator``
    (on ``device``, or on CPU: draws then move) makes init reproducible.
    """

    def __init__(self, n_models: int, in_dim: int, width: int, out_dim: int, layers: int,
                 out_act: str = "none", device: DeviceLike = None,
                 dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None, layer_norm: bool = False) -> None:
        super().__init__()
        if layers < 1:
            raise ValueError("a StackedMLP needs at least one layer")
        if out_act not in ("sigmoid", "relu", "none"):
            raise ValueError(f"out_act must be 'sigmoid', 'relu' or 'none', not {out_act!r}")
        self.n_models, self.in_dim, self.out_dim, self.layers = n_models, in_dim, out_dim, layers
        self.out_act, self.layer_norm = out_act, bool(layer_norm)
        self.dims = [in_dim] + [width] * (layers - 1) + [out_dim]
        for l in range(layers):
            fan_in, fan_out = self.dims[l], self.dims[l + 1]
            self.register_parameter(f"w{l}", nn.Parameter(
                torch.empty(n_models, fan_in, fan_out, device=device, dtype=dtype)))
            self.register_parameter(f"b{l}", nn.Parameter(
                torch.empty(n_models, fan_out, device=device, dtype=dtype)))
        self.reset_parameters(generator)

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

    def forward(self, x: Tensor, models: slice | None = None, logits: bool = False) -> Tensor:
        """(M', B, in) -> (M', B, out), M' the models selected by ``models`` (all if None);
        ``logits`` skips the output activation."""
        sel = models if models is not None else slice(None)
        h = x
        for l in range(self.layers):
            h = torch.baddbmm(self.bias(l)[sel].unsqueeze(1), h, self.weight(l)[sel])
            if l < self.layers - 1:
                if self.layer_norm:
                    h = nn.functional.layer_norm(h, h.shape[-1:])
                h = h.relu_()  # in place: baddbmm does not need its output for backward
        if logits or self.out_act == "none":
            return h
        return torch.sigmoid(h) if self.out_act == "sigmoid" else h.relu()


class StackedEntityNet(_Stacked):
    """M entity encoders run together (the module docstring): tokens with a leading (M, B)
    -> (M, B, out). ``own_extra`` and ``mate_extra`` widen the own and the other defenders'
    tokens (a critic appends actions there). With ``per_intruder`` k > 0 (plan-level
    actions) the head's output is a context of ``width`` (ReLU), and a scorer gives each
    intruder k values from the context, that intruder's embedding and its token:
    (M, B, n_int * k), intruder-major, so one network scores any number of intruders. With
    ``pairs`` (``net.mate_times``) the embeddings first pass two rounds over the (other
    defender, intruder) pairs with the other defenders' intercept times (``_pair_rounds``),
    so that an actor sees which mate is fastest to which intruder, not only the best time."""

    def __init__(self, n_models: int, own_dim: int, int_dim: int, mate_dim: int, embed: int,
                 width: int, out_dim: int, layers: int, out_act: str = "none",
                 device: DeviceLike = None, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None, layer_norm: bool = False,
                 per_intruder: int = 0, pairs: bool = False) -> None:
        super().__init__()
        self.n_models, self.embed, self.per_intruder = n_models, embed, per_intruder
        kw = dict(device=device, dtype=dtype, generator=generator, layer_norm=layer_norm)
        self.intruder = StackedMLP(n_models, int_dim, embed, embed, 2, "relu", **kw)
        self.mate = StackedMLP(n_models, mate_dim, embed, embed, 2, "relu", **kw)
        head_out, head_act = (width, "relu") if per_intruder else (out_dim, out_act)
        self.head = StackedMLP(n_models, own_dim + 4 * embed, width, head_out, layers,
                               head_act, **kw)
        self.score = (StackedMLP(n_models, width + embed + int_dim, width, per_intruder, 2,
                                 "none", **kw) if per_intruder else None)
        self.pairs = None
        if pairs:  # (net.mate_times) two rounds over the (other defender, intruder) pairs
            self.pairs = nn.ModuleDict({
                "first": StackedMLP(n_models, 2 * embed + 2, embed, embed, 2, "relu", **kw),
                "second": StackedMLP(n_models, 3 * embed, embed, embed, 2, "relu", **kw),
                "intruder": StackedMLP(n_models, 3 * embed, embed, embed, 1, "relu", **kw),
                "mate": StackedMLP(n_models, 3 * embed, embed, embed, 1, "relu", **kw)})

    def ordered_parameters(self) -> list[Tensor]:
        return (self.intruder.ordered_parameters() + self.mate.ordered_parameters()
                + self.head.ordered_parameters()
                + (self.score.ordered_parameters() if self.score is not None else [])
                + ([t for m in self.pairs.values() for t in m.ordered_parameters()]
                   if self.pairs is not None else []))

    def forward(self, own: Tensor, ints: Tensor, int_run: Tensor, mates: Tensor,
                mate_run: Tensor, models: slice | None = None, logits: bool = False,
                edges: Tensor | None = None) -> Tensor:
        """own (M', B, d), ints (M', B, n_int, d_i), int_run (M', B, n_int) bool, mates
        (M', B, n_mates, d_m), mate_run (M', B, n_mates), and with pairs the other
        defenders' intercept times edges (M', B, n_mates, n_int) -> (M', B, out)."""
        e_int = self._embed(self.intruder, ints, int_run, models)
        e_mate = self._embed(self.mate, mates, mate_run, models)
        if self.pairs is not None:
            e_int, e_mate = self._pair_rounds(e_int, int_run, ints, e_mate, mate_run, edges,
                                              models)
        pooled_int = self._pool(e_int, int_run, ints.shape[:2])
        pooled_mate = self._pool(e_mate, mate_run, mates.shape[:2])
        joined = torch.cat([own, pooled_int, pooled_mate], -1)
        if self.score is None:
            return self.head(joined, models, logits)
        context = self.head(joined, models)  # (M', B, width), ReLU
        M, B, n = ints.shape[:3]
        tokens = torch.cat([context[:, :, None].expand(-1, -1, n, -1), e_int, ints], -1)
        return self.score(tokens.reshape(M, B * n, -1), models).reshape(M, B, -1)

    def _embed(self, mlp: StackedMLP, tokens: Tensor, run: Tensor, models) -> Tensor | None:
        """The running tokens' embeddings (M', B, n, embed), zero where a token does not
        run; None without tokens."""
        M, B, n, d = tokens.shape
        if n == 0:
            return None
        e = mlp(tokens.reshape(M, B * n, d), models).reshape(M, B, n, self.embed)
        return e * run.to(e.dtype).unsqueeze(-1)

    def _pool(self, e: Tensor | None, run: Tensor, lead: tuple[int, int]) -> Tensor:
        """Masked embeddings (..., n, embed) -> their mean and max over the running ones
        (..., 2 embed); zeros where none runs (and ``lead`` (M', B) zeros without tokens)."""
        if e is None:
            return run.new_zeros(*lead, 2 * self.embed, dtype=self.head.w0.dtype)
        mask = run.to(e.dtype).unsqueeze(-1)
        # embeddings are >= 0 (ReLU) and zero where masked, so a masked one never wins the max
        mean = e.sum(-2) / mask.sum(-2).clamp(min=1.0)
        return torch.cat([mean, e.amax(-2)], -1)

    def _pair_rounds(self, e_int: Tensor, int_run: Tensor, ints: Tensor, e_mate: Tensor | None,
                     mate_run: Tensor, edges: Tensor, models) -> tuple[Tensor, Tensor | None]:
        """Two rounds over the (other defender j, intruder p) pairs: z_jp from both
        embeddings, j's intercept time t_jp to p and this defender's lead over it (the
        intruder token's own time minus t_jp); each mate's summary s_j (pooled over its
        intruders); z'_jp from z_jp and s_j. Each intruder's embedding is then merged with
        its pairs' z' pooled over the mates, each mate's with s_j. Without mates the pooled
        values are zeros."""
        M, B, n, E = e_int.shape
        mlp = lambda m, t: self.pairs[m](t.reshape(M, -1, t.shape[-1]), models)  # noqa: E731
        if e_mate is None:
            zeros = e_int.new_zeros(M, B, n, 2 * E)
            merged = mlp("intruder", torch.cat([e_int, zeros], -1)).reshape(M, B, n, E)
            return merged * int_run.to(e_int.dtype).unsqueeze(-1), None
        k = e_mate.shape[2]
        pair_run = mate_run[:, :, :, None] & int_run[:, :, None, :]  # (M', B, k, n)
        both = pair_run.to(e_int.dtype)[..., None]
        lead = ints[:, :, None, :, -3] - edges  # (M', B, k, n): own time minus the mate's
        pair_in = torch.cat([e_mate[:, :, :, None].expand(-1, -1, -1, n, -1),
                             e_int[:, :, None].expand(-1, -1, k, -1, -1),
                             edges[..., None], lead[..., None]], -1)
        z = mlp("first", pair_in).reshape(M, B, k, n, E) * both
        s = self._pool(z, pair_run, (M, B))  # (M', B, k, 2E): pooled over intruders
        z2 = mlp("second", torch.cat([z, s[:, :, :, None].expand(-1, -1, -1, n, -1)], -1))
        z2 = z2.reshape(M, B, k, n, E) * both
        a = self._pool(z2.transpose(2, 3), pair_run.transpose(2, 3), (M, B))
        e_int = mlp("intruder", torch.cat([e_int, a], -1)).reshape(M, B, n, E)
        e_mate = mlp("mate", torch.cat([e_mate, s], -1)).reshape(M, B, k, E)
        return (e_int * int_run.to(e_int.dtype).unsqueeze(-1),
                e_mate * mate_run.to(e_mate.dtype).unsqueeze(-1))


def _features(features: ObservationFeatures | None, obs_dim: int, entity: bool
              ) -> ObservationFeatures | None:
    """``features`` checked against ``obs_dim``; None when there are none or they are the
    identity (but for an entity encoder, which reads its tokens through them)."""
    if features is not None and features.obs_dim != obs_dim:
        raise ValueError(f"features expect obs_dim {features.obs_dim}, not {obs_dim}")
    if entity and features is None:
        raise ValueError("an entity encoder needs the ObservationFeatures of its scene")
    return None if features is None or (features.is_identity and not entity) else features


def _check_encoder(encoder: str) -> bool:
    if encoder not in ("mlp", "entity"):
        raise ValueError(f"encoder must be 'mlp' or 'entity', not {encoder!r}")
    return encoder == "entity"


class TeamActors(nn.Module):
    """The actors of P teams × n_def defenders, stacked: obs (P, B, n_def, obs_dim) ->
    actions (P, B, n_def, 5) in (0, 1), team p's slot i answered by actor (p, i).

    ``flat()`` / ``load_flat()`` convert all teams to and from (P, D) vectors, D =
    ``dim`` = n_def * ``agent_dim`` (agent-major, see the module docstring). One team:
    ``get_team`` / ``set_team`` (D,); one actor: ``get_slot`` / ``set_slot`` (agent_dim,);
    ``compose(idx)`` builds teams whose slot i is the actor of team ``idx[..., i]``.
    A single team for MADDPG (x_PG) is ``TeamActors(1, ...)``; it trains by autograd.
    ``act`` and ``logits`` take network inputs computed already (``features.inputs``).

    With ``plan`` (a ``plan.PlanCommands``, ``net.action: plan``) each actor outputs
    ``plan.n_classes`` logits over (intruder, mode) instead of 5 action values, and
    ``scene_actions`` turns them into the scene's actions through ``plan`` (which reads the
    scene state for its fixed controller); ``act`` and ``forward`` refuse.
    """

    def __init__(self, n_teams: int, n_def: int, obs_dim: int, layers: int, width: int,
                 device: DeviceLike = None, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 features: ObservationFeatures | None = None, encoder: str = "mlp",
                 embed: int = 32, layer_norm: bool = False, plan=None) -> None:
        super().__init__()
        self.n_teams, self.n_def, self.obs_dim = n_teams, n_def, obs_dim
        self.plan = plan
        self.out_dim = ACT_DIM if plan is None else plan.n_classes
        self.entity = _check_encoder(encoder)
        self.features = _features(features, obs_dim, self.entity)
        M, kw = n_teams * n_def, dict(device=device, dtype=dtype, generator=generator,
                                      layer_norm=layer_norm)
        if self.entity:
            f = self.features
            self.net = StackedEntityNet(M, f.own_dim, f.int_dim, f.mate_dim, embed, width,
                                        ACT_DIM, layers, "sigmoid", **kw,
                                        per_intruder=0 if plan is None else plan.n_modes,
                                        pairs=f.mate_times)
        else:
            in_dim = obs_dim if self.features is None else self.features.out_dim
            self.net = StackedMLP(M, in_dim, width, self.out_dim, layers, "sigmoid", **kw)

    @classmethod
    def from_config(cls, n_teams: int, scene: SceneConfig, net: NetConfig,
                    device: DeviceLike = None, generator: torch.Generator | None = None,
                    features: ObservationFeatures | None = None, plan=None) -> "TeamActors":
        """From a ``SceneConfig`` (n_def, obs_dim) and a ``NetConfig``; ``plan``: the
        ``PlanCommands`` that ``net.action: plan`` needs (``PlanCommands.from_config``)."""
        if (plan is None) != (net.action == "accel"):
            raise ValueError(f"net.action {net.action} with plan commands {plan!r}")
        if features is None:
            features = ObservationFeatures.from_config(scene, net, device)
        return cls(n_teams, scene.n_def, scene.obs_dim, net.layers, net.actor_width,
                   device=device, generator=generator, features=features,
                   encoder=net.encoder, embed=net.embed_width, layer_norm=net.layer_norm,
                   plan=plan)

    @property
    def agent_dim(self) -> int:
        """Parameters of one actor."""
        return self.net.params_per_model

    @property
    def dim(self) -> int:
        """D: parameters of one team (its n_def actors)."""
        return self.n_def * self.agent_dim

    @property
    def device(self) -> torch.device:
        return self.net.ordered_parameters()[0].device

    def inputs(self, obs: Tensor) -> tuple[Tensor, Tensor | None]:
        """Observations (..., obs_dim) -> (network inputs, ego frame or None)."""
        return (obs, None) if self.features is None else self.features.inputs(obs)

    def logits(self, x: Tensor, teams: slice | None = None) -> Tensor:
        """Network inputs (P', B, n_def, F) of the teams ``teams`` (all if None) -> the
        pre-sigmoid outputs (P', B, n_def, 5), in each actor's own frame (plan-level
        actors: (P', B, n_def, n_classes))."""
        P, B, n = x.shape[:3]
        sel = None if teams is None else slice(teams.start * n, teams.stop * n)
        if self.entity:
            xt = x.transpose(1, 2)
            own, ints, int_run, mates, mate_run = self.features.tokens(xt)
            edges = self.features.edges(xt)
            flat = lambda t: t.reshape(P * n, B, *t.shape[3:])  # noqa: E731
            out = self.net(flat(own), flat(ints), flat(int_run), flat(mates), flat(mate_run),
                           sel, logits=True, edges=None if edges is None else flat(edges))
        else:
            out = self.net(x.transpose(1, 2).reshape(P * n, B, x.shape[-1]), sel, logits=True)
        return out.reshape(P, n, B, self.out_dim).transpose(1, 2)

    def scene_actions(self, state, obs: Tensor, teams: slice | None = None) -> Tensor:
        """Observations (P', B, n_def, obs_dim) of the teams ``teams`` (all if None) and the
        scene state of their P' * B episodes (team-major) -> actions (P', B, n_def, 5):
        ``act``'s, or with plan-level actors ``plan``'s for the actors' logits."""
        if self.plan is None:
            return self(obs) if teams is None else self.act(*self.inputs(obs), teams)
        x, _ = self.inputs(obs)
        logits = self.logits(x, teams)
        flat = lambda t: t.reshape(-1, *t.shape[2:])  # noqa: E731
        return self.plan(state, flat(obs), flat(x), flat(logits)).reshape(*obs.shape[:3], ACT_DIM)

    def to_world(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """Actions in the actors' own frame -> the scene's world-frame actions."""
        return actions if frame is None else self.features.commands.to_world(actions, frame)

    def act(self, x: Tensor, frame: Tensor | None, teams: slice | None = None) -> Tensor:
        """Network inputs (P', B, n_def, F) and frames -> world-frame actions (P', B, n_def, 5)."""
        return self.to_world(self.own_actions(x, teams), frame)

    def own_actions(self, x: Tensor, teams: slice | None = None) -> Tensor:
        """``act`` in each actor's own frame (before ``to_world``)."""
        if self.plan is not None:
            raise ValueError("plan-level actors act through scene_actions (they need the state)")
        return torch.sigmoid(self.logits(x, teams))

    def forward(self, obs: Tensor) -> Tensor:
        """obs (P, B, n_def, obs_dim) -> actions (P, B, n_def, 5)."""
        P, n = self.n_teams, self.n_def
        if obs.dim() != 4 or obs.shape[0] != P or obs.shape[2] != n or obs.shape[3] != self.obs_dim:
            raise ValueError(f"obs must be (P={P}, B, n_def={n}, obs_dim={self.obs_dim}), "
                             f"got {tuple(obs.shape)}")
        return self.act(*self.inputs(obs))

    def forward_team(self, obs: Tensor, team: int) -> Tensor:
        """One team only: obs (B, n_def, obs_dim) -> world-frame actions (B, n_def, 5)."""
        n = self.n_def
        if obs.dim() != 3 or obs.shape[1] != n or obs.shape[2] != self.obs_dim:
            raise ValueError(f"obs must be (B, n_def={n}, {self.obs_dim}), got {tuple(obs.shape)}")
        if not 0 <= team < self.n_teams:
            raise IndexError(f"team {team} out of range for {self.n_teams} teams")
        x, frame = self.inputs(obs)
        return self.act(x[None], None if frame is None else frame[None], slice(team, team + 1))[0]

    # ---------------------------------------------------------------- flat vectors (DE)
    def flat(self) -> Tensor:
        """(P, D) detached copy of every team's parameters."""
        return self.net.flat_models().reshape(self.n_teams, self.dim)

    def load_flat(self, x: Tensor) -> None:
        """Set every team from (P, D) vectors (e.g. DE's next population)."""
        if x.shape != (self.n_teams, self.dim):
            raise ValueError(f"expected ({self.n_teams}, {self.dim}), got {tuple(x.shape)}")
        self.net.load_flat_models(x.reshape(self.n_teams * self.n_def, self.agent_dim))

    def get_team(self, team: int) -> Tensor:
        """(D,) copy of one team."""
        return self.flat()[team]

    def set_team(self, team: int, x: Tensor) -> None:
        """Overwrite one team with a (D,) vector."""
        n = self.n_def
        self.net.load_flat_models(x.reshape(n, self.agent_dim), slice(team * n, (team + 1) * n))

    def get_slot(self, team: int, slot: int) -> Tensor:
        """(agent_dim,) copy of the actor in ``slot`` of ``team``."""
        return self.net.flat_models()[team * self.n_def + slot]

    def set_slot(self, team: int, slot: int, x: Tensor) -> None:
        """Overwrite one actor with an (agent_dim,) vector."""
        m = team * self.n_def + slot
        self.net.load_flat_models(x.reshape(1, self.agent_dim), slice(m, m + 1))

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


def resize_teams(teams: Tensor, n_old: int, n_new: int) -> Tensor:
    """Flat teams (..., n_old * agent_dim) as teams of n_new defenders: slot k takes the
    actor of slot k mod n_old (entity encoder: an actor fits every case)."""
    per_slot = teams.reshape(*teams.shape[:-1], n_old, -1)
    return per_slot[..., [k % n_old for k in range(n_new)], :].reshape(*teams.shape[:-1], -1)


class Critics(nn.Module):
    """The n_def centralised MADDPG critics (Eq. 10) on network inputs computed already.

    ``forward(x, actions, frame, own)`` -> (B, n_def, atoms) values (``atoms`` = 1: Q_i;
    more: a distributional critic's logits), column i = critic i. ``x`` (B, n_def, F) are
    all defenders' network inputs, ``actions`` (B, n_def, 5) the played actions, each in
    its defender's own frame; ``own`` (B, n_def, 5), if given, replaces defender i's own
    action in critic i's input only (the actor update of Eq. 9: agent i's fresh action,
    the others' from the buffer).

    - ``encoder="mlp"`` (the paper's): critic i is its own MLP on [all inputs, all actions].
    - ``encoder="entity"``: one entity encoder shared by all defenders, critic i reading
      the scene from defender i's inputs, its own command (2 values) appended to its own
      token and each other defender's command, turned into defender i's frame, to that
      defender's token. Its size does not depend on the team sizes.
    """

    def __init__(self, n_def: int, obs_dim: int, layers: int, width: int,
                 device: DeviceLike = None, dtype: torch.dtype = torch.float32,
                 generator: torch.Generator | None = None,
                 features: ObservationFeatures | None = None, encoder: str = "mlp",
                 embed: int = 32, layer_norm: bool = False, atoms: int = 1) -> None:
        super().__init__()
        self.n_def, self.obs_dim, self.atoms = n_def, obs_dim, atoms
        self.entity = _check_encoder(encoder)
        self.features = _features(features, obs_dim, self.entity)
        kw = dict(device=device, dtype=dtype, generator=generator, layer_norm=layer_norm)
        if self.entity:
            f = self.features
            self.net = StackedEntityNet(1, f.own_dim + 2, f.int_dim, f.mate_dim + 2, embed,
                                        width, atoms, layers, **kw)
            others = [[j for j in range(n_def) if j != i] for i in range(n_def)]
            self.register_buffer("_others", torch.tensor(others, dtype=torch.long, device=device)
                                 .reshape(n_def, n_def - 1), persistent=False)
        else:
            in_dim = obs_dim if self.features is None else self.features.out_dim
            self.in_dim = n_def * (in_dim + ACT_DIM)
            self.net = StackedMLP(n_def, self.in_dim, width, atoms, layers, "none", **kw)

    @classmethod
    def from_config(cls, scene: SceneConfig, net: NetConfig, device: DeviceLike = None,
                    generator: torch.Generator | None = None, atoms: int = 1,
                    features: ObservationFeatures | None = None) -> "Critics":
        if features is None:
            features = ObservationFeatures.from_config(scene, net, device)
        return cls(scene.n_def, scene.obs_dim, net.layers, net.critic_width,
                   device=device, generator=generator, features=features,
                   encoder=net.encoder, embed=net.embed_width, layer_norm=net.layer_norm,
                   atoms=atoms)

    def forward(self, x: Tensor, actions: Tensor, frame: Tensor | None = None,
                own: Tensor | None = None) -> Tensor:
        n = self.n_def
        if x.dim() != 3 or x.shape[1] != n or actions.shape != (x.shape[0], n, ACT_DIM):
            raise ValueError(f"inputs must be (B, {n}, F) and actions (B, {n}, 5), got "
                             f"{tuple(x.shape)} and {tuple(actions.shape)}")
        out = self._entity(x, actions, frame, own) if self.entity else self._mlp(x, actions, own)
        return out.squeeze(-1) if self.atoms == 1 else out

    def _mlp(self, x: Tensor, actions: Tensor, own: Tensor | None) -> Tensor:
        n, B = self.n_def, x.shape[0]
        o = x.reshape(1, B, -1).expand(n, B, x.shape[1] * x.shape[2])
        if own is None:
            a = actions.reshape(1, B, n * ACT_DIM).expand(n, B, n * ACT_DIM)
        else:
            a = own_action_inputs(actions, own).reshape(n, B, n * ACT_DIM)
        return self.net(torch.cat([o, a], dim=-1)).transpose(0, 1)  # (B, n_def, atoms)

    def _entity(self, x: Tensor, actions: Tensor, frame: Tensor | None,
                own: Tensor | None) -> Tensor:
        n, B = self.n_def, x.shape[0]
        cmd = clipped_command(actions)  # (B, n, 2), each in its own frame
        own_cmd = cmd if own is None else clipped_command(own)
        world = cmd if frame is None else rotate(cmd, frame, +1)
        mate_cmd = world[:, self._others]  # (B, n, n-1, 2): critic i's other defenders
        if frame is not None:
            mate_cmd = rotate(mate_cmd, frame[:, :, None], -1)  # into defender i's frame
        own_t, ints, int_run, mates, mate_run = self.features.tokens(x)
        own_t = torch.cat([own_t, own_cmd], -1)
        mates = torch.cat([mates, mate_cmd], -1)
        flat = lambda t: t.reshape(1, B * n, *t.shape[2:])  # noqa: E731
        out = self.net(flat(own_t), flat(ints), flat(int_run), flat(mates), flat(mate_run))
        return out.reshape(B, n, self.atoms)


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
    (B, n_def, obs_dim) -> actions (B, n_def, 5), deterministic, no gradients. The actors see
    only their observations; the state is read only by a plan-level action's fixed
    controller (``plan.py``); no teacher may decide inside it (``teachers.py``). Reads the
    live weights, so it follows later updates of ``actors``."""

    def policy(state: object, obs: Tensor) -> Tensor:
        with torch.no_grad(), learned_team_plays():
            if actors.plan is not None:
                return actors.scene_actions(state, obs[None], slice(team_index, team_index + 1))[0]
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
            a = actors.scene_actions(state, obs.reshape(actors.n_teams, PB // actors.n_teams, n, d))
        return a.reshape(PB, n, ACT_DIM)

    return policy
