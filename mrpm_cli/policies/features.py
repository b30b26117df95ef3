"""Fixed (parameter-free) transforms from the defender observation to network inputs.

The observation is SPEC §1's and enters the replay buffer unchanged; these transforms
only decide what the first dense layer of an actor or critic sees (``net.*`` keys):

- ``rel_pos_scale``: the relative positions rho_ij / b_c are multiplied by this factor.
- ``sort_intruders``: the intruder blocks are reordered nearest first (running ones
  before done ones, by the distance in the current half p^t; the previous half p^{t-1}
  follows the same order), so that "the nearest intruder" is always the same inputs.
- ``polar_inputs``: for every other agent in both halves, its distance and unit direction
  (3 values, computed from the scaled relative position) are appended.
- ``ego_frame``: every 2D vector of the observation (the own position taken relative to
  the region's centre) is first turned into the frame whose x axis points from the
  defender to its nearest running intruder in the current half (``frame``; the world
  frame when none runs). The actor's five outputs are then a command in that frame, which
  ``commands`` (``frames.CommandFrames``) turns into the scene's world-frame action. Pure
  pursuit is then one constant output, whatever the bearing of the intruder.
- ``velocity_gain`` (``net.velocity_commands``, needs ``ego_frame``): the actor's command
  is a desired velocity (``frames.py``); ``frame`` carries the own velocity v / v_max,def
  for it.
- ``intercept`` (``net.intercept_inputs``): for every intruder (in the order of the
  intruder blocks), the predicted time each defender needs to intercept it and its own
  arrival time at the region (``intercept.intercept_inputs``), each min(t, T) / 10 s:
  n_int (n_def + 1) values. These are what a plan over intercept chains (``assign``) is
  scored from.
- ``mate_times`` (``net.mate_times``, token layout with ``intercept``): the other
  defenders' intercept times to every intruder, (n_def - 1) n_int values after the
  tokens (``edges``), where an intruder token holds only their best.

Layout of the observation (SPEC §1): two halves [p^{t-1}, p^t], each N = n_def + n_int
blocks of 5 values; block 0 is the defender itself [x, y, vx, vy, Run], blocks 1..N-1
the others [rho_ij (2), v_ij (2), Run_j], defenders first, then intruders.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ..config import NetConfig, SceneConfig
from ..scene.geometry import first_argmin
from .frames import CommandFrames
from .intercept import intercept_inputs

Tensor = torch.Tensor

BLOCK = 5  # values per agent block in one half of the observation
POLAR = 3  # distance and unit direction per other agent
TIME_UNIT = 10.0  # seconds per unit of an intercept input


class ObservationFeatures(nn.Module):
    """(..., obs_dim) observations -> (..., out_dim) network inputs; the identity when
    every option is off (``is_identity``)."""

    def __init__(self, n_def: int, n_int: int, rel_pos_scale: float = 1.0,
                 sort_intruders: bool = False, polar_inputs: bool = False,
                 ego_frame: bool = False, center: tuple[float, float] = (0.5, 0.5),
                 velocity_gain: float | None = None, intercept: SceneConfig | None = None,
                 tokens: bool = False, device: torch.device | str | None = None,
                 mate_times: bool = False) -> None:
        super().__init__()
        self.n_def, self.n_int, self.n_agents = n_def, n_int, n_def + n_int
        self.obs_dim = 2 * self.n_agents * BLOCK
        self.rel_pos_scale = float(rel_pos_scale)
        self.sort_intruders, self.polar_inputs = bool(sort_intruders), bool(polar_inputs)
        self.ego_frame = bool(ego_frame)
        if velocity_gain is not None and not self.ego_frame:
            raise ValueError("velocity commands need an ego frame")
        self.commands = CommandFrames(velocity_gain)  # the actors' commands to the world frame
        self.frame_dim = self.commands.dim if self.ego_frame else 0  # values per frame
        # the ego frame's own position is taken from the region's centre (normalised, rho_c / b_c)
        origin = torch.zeros(self.n_agents, 2, device=device)
        origin[0] = torch.tensor([float(c) for c in center], device=device)
        self.register_buffer("origin", origin, persistent=False)
        # per block (position, velocity) x the origin's x, and y: subtracted from both at once
        # (a velocity minus 0 is itself); the scale of the relative positions likewise
        shift = torch.zeros(2, self.n_agents, 2, device=device)
        shift[:, :, 0] = origin.T
        self.register_buffer("_shift", shift[:, None, :, :, None], persistent=False)
        scale = torch.ones(self.n_agents, 2, device=device)
        scale[1:, 0] = float(rel_pos_scale)
        self.register_buffer("_scale", scale[None, :, :, None], persistent=False)
        earlier = torch.ones(n_int, n_int, dtype=torch.bool, device=device).tril(-1)[:, :, None]
        self.register_buffer("_earlier", earlier, persistent=False)  # [j, k]: k < j
        self.intercept = intercept  # the scene whose speeds and sizes the times use
        others = 2 * (self.n_agents - 1)
        self.flat_dim = (self.obs_dim + (others * POLAR if self.polar_inputs else 0)
                         + (n_int * (n_def + 1) if intercept is not None else 0))
        self._token_index(device)
        # ``tokens``: the inputs laid out token by token (own, intruders, other defenders), so
        # that ``tokens`` is a view; the entity encoder's layout
        self.token_layout = bool(tokens)
        self.mate_times = bool(mate_times)
        if self.mate_times and not (self.token_layout and intercept is not None):
            raise ValueError("mate times need the token layout and intercept inputs")
        self.tokens_end = self.own_dim + n_int * self.int_dim + (n_def - 1) * self.mate_dim
        self.out_dim = (self.tokens_end + (n_def - 1) * n_int * self.mate_times
                        if self.token_layout else self.flat_dim)

    def _token_index(self, device) -> None:
        """Where each entity token's values sit in the network input (``tokens``)."""
        N, nd = self.n_agents, self.n_def

        def block(b: int) -> list[int]:  # an agent's block in both halves, then its polar values
            idx = [h * N * BLOCK + b * BLOCK + v for h in range(2) for v in range(BLOCK)]
            if self.polar_inputs and b > 0:
                idx += [self.obs_dim + (h * (N - 1) + b - 1) * POLAR + c
                        for h in range(2) for c in range(POLAR)]
            return idx

        self.register_buffer("_own_idx", torch.tensor(block(0), device=device), persistent=False)
        self.register_buffer("_int_idx", torch.tensor([block(b) for b in range(nd, N)],
                                                      device=device), persistent=False)
        self.register_buffer("_mate_idx", torch.tensor(
            [block(b) for b in range(1, nd)], dtype=torch.long, device=device).reshape(
            nd - 1, len(block(1))), persistent=False)
        self.own_dim = BLOCK * 2
        self.mate_dim = self._int_idx.shape[1]
        self.int_dim = self.mate_dim + (3 if self.intercept is not None else 0)

    def tokens(self, x: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Network inputs (..., out_dim) -> the entity encoder's tokens: own (..., own_dim),
        intruders (..., n_int, int_dim) and whether each runs (..., n_int), other defenders
        (..., n_def - 1, mate_dim) and whether each runs. An intruder token holds its blocks
        of both halves, its polar values and, with intercept inputs, this defender's
        intercept time, the other defenders' best and the arrival time: values that do not
        depend on the team sizes."""
        run_at = BLOCK + 4  # the current half's Run value in a token
        if self.token_layout:  # views of the inputs
            a, b = self.own_dim, self.own_dim + self.n_int * self.int_dim
            own = x[..., :a]
            ints = x[..., a:b].unflatten(-1, (self.n_int, self.int_dim))
            mates = x[..., b:self.tokens_end].unflatten(-1, (self.n_def - 1, self.mate_dim))
        else:
            own = x[..., self._own_idx]
            ints = x[..., self._int_idx]
            mates = x[..., self._mate_idx]
            if self.intercept is not None:
                ints = torch.cat([ints, self._token_times(
                    x[..., -self.n_int * (self.n_def + 1):].unflatten(-1, (self.n_int, -1)))], -1)
        return own, ints, ints[..., run_at] > 0.5, mates, mates[..., run_at] > 0.5

    def edges(self, x: Tensor) -> Tensor | None:
        """Network inputs (..., out_dim) -> with ``mate_times``, each other defender's
        intercept time to each intruder (..., n_def - 1, n_int), the mates in their token
        order and the intruders in theirs (a view); None without."""
        if not self.mate_times:
            return None
        return x[..., self.tokens_end:].unflatten(-1, (self.n_def - 1, self.n_int))

    def _token_times(self, t: Tensor) -> Tensor:
        """Intercept inputs (..., n_int, n_def + 1) -> per intruder, this defender's time, the
        other defenders' best and the arrival time (..., n_int, 3)."""
        nd = self.n_def
        never = torch.full_like(t[..., 0], self.intercept.horizon / TIME_UNIT)
        best_mate = t[..., 1:nd].amin(-1) if nd > 1 else never
        return torch.stack([t[..., 0], best_mate, t[..., nd]], -1)

    @classmethod
    def from_config(cls, scene: SceneConfig, net: NetConfig,
                    device: torch.device | str | None = None) -> "ObservationFeatures":
        center = tuple(c / scene.arena for c in scene.center)
        gain = (scene.def_v_max / (scene.dt * scene.def_a_max) if net.velocity_commands
                else None)
        intercept = scene if net.intercept_inputs else None
        return cls(scene.n_def, scene.n_int, net.rel_pos_scale, net.sort_intruders,
                   net.polar_inputs, net.ego_frame, center, gain, intercept,
                   net.encoder == "entity", device, net.mate_times)

    @property
    def is_identity(self) -> bool:
        return (self.rel_pos_scale == 1.0 and not self.sort_intruders and not self.polar_inputs
                and not self.ego_frame and self.intercept is None and not self.token_layout)

    def frame(self, obs: Tensor) -> Tensor | None:
        """(..., obs_dim) -> (..., 2): the unit vector from the defender to its nearest
        running intruder in the current half, (1, 0) when none runs; with velocity commands
        (..., 4), the own velocity v / v_max,def of the current half appended; None without
        ``ego_frame``. Constant for gradients."""
        if not self.ego_frame:
            return None
        return self.inputs(obs, frame_only=True)[1]

    def _frame_bl(self, x: Tensor, key: Tensor) -> Tensor:
        """Batch-last observations (2, N, 5, R) and their ``_intruder_key`` -> the frame,
        batch-last (2 or 4, R)."""
        now = x[1, self.n_def:]  # (n_int, 5, R)
        nearest = first_argmin(key, 0)  # (R,)
        rel = now[:, :2].gather(0, nearest[None, None].expand(1, 2, -1))[0]  # (2, R)
        norm = torch.sqrt(rel[0] * rel[0] + rel[1] * rel[1])
        found = key.gather(0, nearest[None])[0].isfinite() & (norm > 0)
        inv = torch.where(found, 1.0 / norm.clamp_min(1e-12), torch.zeros_like(norm))
        axis = torch.stack([torch.where(found, rel[0] * inv, torch.ones_like(norm)), rel[1] * inv])
        if self.commands.velocity_gain is None:
            return axis
        return torch.cat([axis, x[1, 0, 2:4]], 0)  # and the own velocity

    def forward(self, obs: Tensor, frame: Tensor | None = None) -> Tensor:
        """``frame``: ``self.frame(obs)`` when the caller has it already."""
        return self.inputs(obs, frame)[0]

    def compile_inputs(self) -> None:
        """Replace ``inputs`` by its ``torch.compile``d version (any batch size)."""
        if not self.is_identity:
            self.inputs = torch.compile(self.inputs, dynamic=True)

    def inputs(self, obs: Tensor, frame: Tensor | None = None, frame_only: bool = False
               ) -> tuple[Tensor, Tensor | None]:
        """(network inputs (..., out_dim), ego frame (..., 2 or 4) or None) in one pass.

        Computed batch-last, as the scene's kernels are: the rows are moved to the innermost
        axis, where torch's CPU kernels vectorise, every value is one contiguous (R,) slice,
        and the result is moved back once."""
        if self.is_identity:
            return obs, None
        rows = _Rows(obs)
        R = rows.count
        x = rows.batch_last(obs.detach()).reshape(2, self.n_agents, BLOCK, R)
        key = _intruder_key(x[1, self.n_def:])  # (n_int, R), for the frame and the order
        if frame is None and self.ego_frame:
            fr = self._frame_bl(x, key)
            frame = rows.batch_first(fr)
            if frame_only:
                return obs, frame
        elif frame is not None:
            fr = rows.batch_last(frame)  # (2 or 4, R)
        fx, fy = (fr[0], fr[1]) if frame is not None else (None, None)
        out = torch.empty(self.flat_dim, R, dtype=obs.dtype, device=obs.device)
        blocks = out[:self.obs_dim].view(2, self.n_agents, BLOCK, R)
        if self.intercept is not None:
            times = intercept_inputs(x[1], self.n_def, self.intercept,
                                     self.origin[0]) / TIME_UNIT  # (n_int, n_def + 1, R)
        # (2, N, position / velocity, R): the x components, and the y components
        xs, ys = x[:, :, :4].unflatten(2, (2, 2)).unbind(3)
        if self.ego_frame:
            shift = self._shift.to(obs.dtype)
            xs, ys = xs - shift[0], ys - shift[1]
            xs, ys = fx * xs + fy * ys, fx * ys - fy * xs  # into the frame of (fx, fy)
        if self.rel_pos_scale != 1.0:
            scale = self._scale.to(obs.dtype)
            xs, ys = xs * scale, ys * scale
        kin = blocks[:, :, :4].unflatten(2, (2, 2))
        kin[:, :, :, 0], kin[:, :, :, 1] = xs, ys
        blocks[:, :, 4] = x[:, :, 4]
        if self.sort_intruders and self.n_int > 1:
            rank = self._ranks(key)  # (n_int, R): each intruder's place
            ints = blocks[:, self.n_def:]  # (2, n_int, 5, R)
            ints.copy_(torch.empty_like(ints).scatter_(
                1, rank[None, :, None].expand_as(ints), ints))
            if self.intercept is not None:
                times = torch.empty_like(times).scatter_(0, rank[:, None].expand_as(times), times)
        at = self.obs_dim
        if self.polar_inputs:
            rel = blocks[:, 1:, :2]  # (2, N-1, 2, R), already turned and scaled
            dist = torch.sqrt(rel[:, :, 0] * rel[:, :, 0] + rel[:, :, 1] * rel[:, :, 1])
            inv = torch.where(dist > 0, 1.0 / dist.clamp_min(1e-12), torch.zeros_like(dist))
            polar = out[at:at + 2 * (self.n_agents - 1) * POLAR].view(2, self.n_agents - 1, POLAR, R)
            polar[:, :, 0] = dist
            polar[:, :, 1:] = rel * inv[:, :, None]
            at += polar[..., 0].numel()
        if self.intercept is not None:
            out[at:] = times.reshape(-1, R)
        if self.token_layout:
            out = self._as_tokens(out, times if self.intercept is not None else None)
        return rows.batch_first(out), frame

    def _as_tokens(self, out: Tensor, times: Tensor | None) -> Tensor:
        """Flat inputs, batch-last (flat_dim, R) -> the token layout (out_dim, R)."""
        R = out.shape[-1]
        ints = out[self._int_idx.reshape(-1)].view(self.n_int, -1, R)
        if times is not None:
            ints = torch.cat([ints, self._token_times(times.movedim(-1, 0)).movedim(0, -1)], 1)
        parts = [out[self._own_idx], ints.reshape(-1, R), out[self._mate_idx.reshape(-1)]]
        if self.mate_times:  # times (n_int, n_def + 1, R): the mates' columns, mate-major
            parts.append(times[:, 1:self.n_def].transpose(0, 1).reshape(-1, R))
        return torch.cat(parts)

    def intruder_ranks(self, obs: Tensor) -> Tensor:
        """Observations (..., obs_dim) -> the place of each intruder (..., n_int) among the
        intruder inputs: intruder j (the scene's index) is the ``[..., j]``-th intruder the
        networks see (the identity without ``sort_intruders``)."""
        if not (self.sort_intruders and self.n_int > 1):
            return torch.arange(self.n_int, device=obs.device).expand(*obs.shape[:-1], self.n_int)
        rows = _Rows(obs)
        x = rows.batch_last(obs.detach()).reshape(2, self.n_agents, BLOCK, rows.count)
        return rows.batch_first(self._ranks(_intruder_key(x[1, self.n_def:])))

    def intruder_running(self, x: Tensor) -> Tensor:
        """Network inputs (..., out_dim) -> whether the intruder at each input place runs
        (..., n_int), from its current Run value."""
        if self.token_layout:
            return self.tokens(x)[2]
        return x[..., self._int_idx[:, BLOCK + 4]] > 0.5

    def _ranks(self, key: Tensor) -> Tensor:
        """``_intruder_key`` (n_int, R) -> each intruder's place (n_int, R) when ordered by
        distance, running ones first, ties by slot."""
        before = key[None, :] < key[:, None]  # [j, k]: intruder k comes before j
        ties = (key[None, :] == key[:, None]) & self._earlier  # an earlier slot first
        return (before | ties).sum(1)


class _Rows:
    """The rows (every axis but the last) of a (..., D) tensor, in the order in which its
    storage holds them: the scene's observations are value-major views ((10N, n_def, B)
    storage), whose rows ``batch_last`` then reads without a copy as (D, R) with every
    value one contiguous slice; other tensors give their rows in index order. Computing
    per row, the order changes no value."""

    def __init__(self, like: Tensor) -> None:
        last = like.dim() - 1
        order = sorted(range(last), key=lambda d: -like.stride(d))  # rows, outermost first
        if not (like.dim() > 1 and like.stride(last) >= max(like.stride()[:last])
                and like.permute([last] + order).is_contiguous()):
            order = list(range(last))
        self.order, self.shape = order, like.shape[:-1]
        self.inverse = [1 + order.index(d) for d in range(last)] + [0]
        self.count = math.prod(self.shape)

    def batch_last(self, t: Tensor) -> Tensor:
        """A tensor (..., d) with these rows -> (d, R), rows in this order."""
        return t.permute([t.dim() - 1] + self.order).reshape(t.shape[-1], self.count)

    def batch_first(self, t: Tensor) -> Tensor:
        """(d, R) in this order -> a (..., d) view."""
        return t.reshape(t.shape[0], *(self.shape[d] for d in self.order)).permute(self.inverse)


def _intruder_key(now: Tensor) -> Tensor:
    """Intruder blocks of the current half, batch-last (n_int, 5, R) -> squared distance
    (n_int, R), inf for done intruders: the order of ``sort_intruders`` and the nearest of
    ``frame``."""
    d2 = now[:, 0] * now[:, 0] + now[:, 1] * now[:, 1]
    return torch.where(now[:, 4] > 0.5, d2, torch.full_like(d2, float("inf")))
