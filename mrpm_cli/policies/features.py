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
  frame when none runs). The actor's five outputs are then a command in that frame:
  ``actions_to_world`` turns them back into the scene's world-frame action, and critics
  see each defender's played action in its own frame (``actions_to_ego``). Pure pursuit
  is then one constant output, whatever the bearing of the intruder.
- ``velocity_gain`` (``net.velocity_commands``, needs ``ego_frame``): the actor's command
  c (norm <= 1) is a desired velocity c v_max,def rather than an acceleration; the
  scene's action is the velocity control a = clip((c v_max,def - v) / dt, a_max), i.e.
  the acceleration command clip(gain (c - v / v_max,def), 1) with gain = v_max,def /
  (dt a_max,def). Turning to a new intruder, or holding still, is then one constant
  output too. ``frame`` carries the own velocity v / v_max,def for it.
- ``intercept`` (``net.intercept_inputs``): for every intruder (in the order of the
  intruder blocks), the predicted time each defender needs to intercept it (this defender
  first, then the others by index; ``scripted.intercept_time`` at v_max,def from the
  defender's velocity, with the turning loss) and its own straight-line arrival time at
  the region at v_max,int, from the current half: n_int (n_def + 1) values, each
  min(t, T) / 10 s; a done intruder or a done defender gives T / 10 ("never"). These are
  what a plan over intercept chains (``assign``) is scored from.

Layout of the observation (SPEC §1): two halves [p^{t-1}, p^t], each N = n_def + n_int
blocks of 5 values; block 0 is the defender itself [x, y, vx, vy, Run], blocks 1..N-1
the others [rho_ij (2), v_ij (2), Run_j], defenders first, then intruders.
"""

from __future__ import annotations

import torch
from torch import nn

from ..config import NetConfig, SceneConfig
from .intercept import accel_to_action, action_command, intercept_time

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
                 device: torch.device | str | None = None) -> None:
        super().__init__()
        self.n_def, self.n_int, self.n_agents = n_def, n_int, n_def + n_int
        self.obs_dim = 2 * self.n_agents * BLOCK
        self.rel_pos_scale = float(rel_pos_scale)
        scale = torch.ones(self.n_agents, BLOCK, device=device)  # per value of one half
        scale[1:, :2] = self.rel_pos_scale
        self.register_buffer("scale", scale, persistent=False)
        self.sort_intruders, self.polar_inputs = bool(sort_intruders), bool(polar_inputs)
        self.ego_frame = bool(ego_frame)
        if velocity_gain is not None and not (self.ego_frame and velocity_gain > 0):
            raise ValueError("velocity commands need an ego frame and a positive gain")
        self.velocity_gain = velocity_gain
        # the ego frame's own position is taken from the region's centre (normalised, rho_c / b_c)
        origin = torch.zeros(self.n_agents, 2, device=device)
        origin[0] = torch.tensor([float(c) for c in center], device=device)
        self.register_buffer("origin", origin, persistent=False)
        self.intercept = intercept  # the scene whose speeds and sizes the times use
        others = 2 * (self.n_agents - 1)
        self.out_dim = (self.obs_dim + (others * POLAR if self.polar_inputs else 0)
                        + (n_int * (n_def + 1) if intercept is not None else 0))

    @classmethod
    def from_config(cls, scene: SceneConfig, net: NetConfig,
                    device: torch.device | str | None = None) -> "ObservationFeatures":
        center = tuple(c / scene.arena for c in scene.center)
        gain = (scene.def_v_max / (scene.dt * scene.def_a_max) if net.velocity_commands
                else None)
        intercept = scene if net.intercept_inputs else None
        return cls(scene.n_def, scene.n_int, net.rel_pos_scale, net.sort_intruders,
                   net.polar_inputs, net.ego_frame, center, gain, intercept, device)

    @property
    def is_identity(self) -> bool:
        return (self.rel_pos_scale == 1.0 and not self.sort_intruders and not self.polar_inputs
                and not self.ego_frame and self.intercept is None)

    def frame(self, obs: Tensor) -> Tensor | None:
        """(..., obs_dim) -> (..., 2): the unit vector from the defender to its nearest
        running intruder in the current half, (1, 0) when none runs; with velocity commands
        (..., 4), the own velocity v / v_max,def of the current half appended; None without
        ``ego_frame``. Constant for gradients."""
        if not self.ego_frame:
            return None
        current = obs.detach().reshape(*obs.shape[:-1], 2, self.n_agents, BLOCK)[..., 1, :, :]
        now = current[..., self.n_def:, :]
        key = _intruder_key(now)
        nearest = key.argmin(-1, keepdim=True)  # (..., 1)
        rel = torch.gather(now[..., :2], -2, nearest.unsqueeze(-1).expand(*nearest.shape, 2))
        rel = rel.squeeze(-2)
        norm = rel.norm(dim=-1, keepdim=True)
        found = key.gather(-1, nearest).isfinite() & (norm > 0)
        axis = torch.where(found, rel / norm.clamp_min(1e-12), torch.tensor([1.0, 0.0],
                           dtype=obs.dtype, device=obs.device).expand_as(rel))
        if self.velocity_gain is None:
            return axis
        return torch.cat([axis, current[..., 0, 2:4]], -1)  # and the own velocity

    def actions_to_world(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """Ego-frame actions (..., 5) -> the scene's world-frame actions (identity without
        ``ego_frame``); ``frame`` (..., 2 or 4) broadcasts against ``actions[..., 0]``. With
        velocity commands, the turned command is a desired velocity and the action flies the
        velocity control toward it."""
        if frame is None:
            return actions
        command = _rotate(_command(actions), frame, +1)
        if self.velocity_gain is not None:
            command = _clip_unit(self.velocity_gain * (command - frame[..., 2:4]))
        return _from_command(command, actions[..., 4])

    def actions_to_ego(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """World-frame actions (..., 5) -> the same command in the ego frame."""
        if frame is None:
            return actions
        return _from_command(_rotate(_command(actions), frame, -1), actions[..., 4])

    def forward(self, obs: Tensor, frame: Tensor | None = None) -> Tensor:
        """``frame``: ``self.frame(obs)`` when the caller has it already."""
        if self.is_identity:
            return obs
        lead = obs.shape[:-1]
        o = obs.reshape(*lead, 2, self.n_agents, BLOCK)
        times = None if self.intercept is None else self._intercept_times(o[..., 1, :, :])
        if self.ego_frame:
            o = self._in_ego_frame(o, self.frame(obs) if frame is None else frame)
        if self.rel_pos_scale != 1.0:
            o = o * self.scale
        if self.sort_intruders and self.n_int > 1:
            o, times = self._sorted(o, times)
        parts = [o.reshape(*lead, self.obs_dim)]
        if self.polar_inputs:
            rel = o[..., 1:, :2]  # (..., 2, N-1, 2), already scaled
            dist = rel.norm(dim=-1, keepdim=True)
            unit = torch.where(dist > 0, rel / dist.clamp_min(1e-12), torch.zeros_like(rel))
            parts.append(torch.cat([dist, unit], dim=-1).reshape(*lead, -1))
        if times is not None:
            parts.append(times.reshape(*lead, -1))
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)

    def _intercept_times(self, now: Tensor) -> Tensor:
        """The current half's blocks (..., N, 5), world frame, unscaled -> (..., n_int,
        n_def + 1): per intruder, each defender's intercept time (own first) and the
        intruder's arrival time, as min(t, T) / TIME_UNIT."""
        m, nd = self.intercept, self.n_def
        own = now[..., 0, :]
        own_vel = own[..., 2:4] * m.def_v_max
        mates = now[..., 1:nd, :]
        ints = now[..., nd:, :]
        # each defender's position and velocity relative to / as seen from this one
        start = torch.cat([torch.zeros_like(own[..., None, :2]), mates[..., :2]], -2) * m.arena
        vel = torch.cat([own_vel[..., None, :], mates[..., 2:4] * m.def_v_max + own_vel[..., None, :]], -2)
        d_run = torch.cat([torch.ones_like(own[..., None, 4]), mates[..., 4]], -1) > 0.5
        i_pos = ints[..., :2] * m.arena  # relative to this defender
        i_vel = ints[..., 2:4] * m.def_v_max + own_vel[..., None, :]
        i_run = ints[..., 4] > 0.5
        tau = intercept_time(i_pos[..., None, :, :] - start[..., :, None, :], i_vel[..., None, :, :],
                             vel[..., :, None, :], m.def_v_max, m.def_a_max)  # (..., nd, n_int)
        tau = torch.where(d_run[..., :, None] & i_run[..., None, :], tau,
                          torch.full_like(tau, m.horizon))
        from_center = own[..., None, :2] * m.arena - self.origin[0].to(now.dtype) * m.arena + i_pos
        arrive = ((from_center.norm(dim=-1) - m.region_radius) / m.int_v_max).clamp(min=0)
        arrive = torch.where(i_run, arrive, torch.full_like(arrive, m.horizon))
        times = torch.cat([tau.transpose(-1, -2), arrive[..., None]], -1)
        return times.clamp(max=m.horizon) / TIME_UNIT

    def _in_ego_frame(self, o: Tensor, frame: Tensor) -> Tensor:
        """Blocks (..., 2, N, 5) with positions and velocities in the ego frame; the own
        position is taken relative to the region's centre first (``origin``)."""
        pos = o[..., :2] - self.origin.to(o.dtype)
        b = frame[..., None, None, :]
        return torch.cat([_rotate(pos, b, -1), _rotate(o[..., 2:4], b, -1), o[..., 4:]], -1)

    def _sorted(self, o: Tensor, times: Tensor | None = None) -> tuple[Tensor, Tensor | None]:
        """Intruder blocks of both halves (and the rows of ``times``, per intruder) ordered
        by the current half's distance, running intruders first (ties keep the slot order)."""
        nd = self.n_def
        ints = o[..., nd:, :]  # (..., 2, n_int, 5)
        order = _intruder_key(ints[..., 1, :, :]).argsort(dim=-1, stable=True)  # (..., n_int); done blocks are all zero
        idx = order.unsqueeze(-2).unsqueeze(-1).expand(ints.shape)
        o = torch.cat([o[..., :nd, :], torch.gather(ints, -2, idx)], dim=-2)
        if times is not None:
            times = torch.gather(times, -2, order.unsqueeze(-1).expand(times.shape))
        return o, times


def _intruder_key(now: Tensor) -> Tensor:
    """Intruder blocks of one half (..., n_int, 5) -> squared distance (..., n_int), inf for
    done intruders: the order of ``sort_intruders`` and the nearest of ``frame``."""
    dist2 = now[..., :2].square().sum(-1)
    return torch.where(now[..., 4] > 0.5, dist2, torch.full_like(dist2, float("inf")))


def _rotate(v: Tensor, u: Tensor, direction: int) -> Tensor:
    """v (..., 2) from the frame whose x axis is the unit vector u (its first two values)
    to the world frame (+1), or from the world frame to that frame (-1)."""
    c, s = u[..., 0], u[..., 1] * direction
    return torch.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


def _command(actions: Tensor) -> Tensor:
    """The acceleration command (right - left, up - down) of actions (..., 5), clipped to
    norm 1 as the scene clips a_max times it to a_max."""
    return _clip_unit(action_command(actions))


def _clip_unit(v: Tensor) -> Tensor:
    """Vectors (..., 2) scaled down to norm 1 where they are longer."""
    norm = v.norm(dim=-1, keepdim=True)
    return v / torch.where(norm > 1, norm, torch.ones_like(norm))


def _from_command(v: Tensor, stop: Tensor) -> Tensor:
    """A command (..., 2) of norm <= 1 -> actions (..., 5) in [0, 1], the actor's stop kept."""
    return torch.cat([accel_to_action(v, 1.0)[..., :4], stop.unsqueeze(-1)], -1)
