"""The simple scripted defenders (``static``, ``drift``, ``greedy``) and their shared base.

Every scripted policy is built as ``Policy(scene_cfg)`` and called as
``policy(state, obs)``; it returns (B, n_def, 5) actions in [0, 1] (up, down, left, right,
stop) on the state's device and dtype. They read the true scene state (positions,
velocities, Run flags), not the observation, and never loop in Python over episodes,
defenders or intruders.

- ``static``: defenders stand still (paper Fig. 3, "static defenders").
- ``drift``: the paper's inefficient defenders (Fig. 3): attracted to the nearest running
  intruder with acceleration and speed limited to 1, by velocity control.
- ``greedy``: each defender chases its nearest running intruder at full speed, aiming at
  the lead-pursuit intercept point against the intruder's current velocity.

The strongest one, ``assign``, is in ``assign.py``; the registry of names in
``scripted.py``.
"""

from __future__ import annotations

import torch

from ..config import SceneConfig
from ..scene.geometry import clip_norm, norm2 as _norm, unit
from .intercept import accel_to_action, lead_time

__all__ = ["Drift", "Greedy", "Scripted", "Static", "recall"]


def recall(keys: torch.Tensor, values: torch.Tensor, seeds: torch.Tensor,
           missing: int | float) -> torch.Tensor:
    """``values`` (K, ...) stored per episode seed ``keys`` (K,), looked up for ``seeds``
    (B,); ``missing`` where a seed has none. A scripted policy's memory of the last step,
    valid when the batch has dropped finished episodes or is another subset of the
    episodes (a batch's seeds are distinct)."""
    if keys.shape == seeds.shape and bool((keys == seeds).all()):
        return values
    order = keys.argsort()
    at = torch.searchsorted(keys[order], seeds).clamp(max=keys.shape[0] - 1)
    row = order[at]
    found = keys[row] == seeds
    out = values[row]
    fill = torch.full_like(out, missing)
    return torch.where(found.reshape(-1, *([1] * (out.dim() - 1))), out, fill)


class Scripted:
    """Shared plumbing: the state split into defenders and intruders."""

    def __init__(self, scene_cfg: SceneConfig):
        self.cfg = scene_cfg
        self.nd, self.m = scene_cfg.n_def, scene_cfg.n_int

    def _center(self, like: torch.Tensor) -> torch.Tensor:
        return torch.tensor(self.cfg.center, device=like.device, dtype=like.dtype)

    def _split(self, state):
        nd = self.nd
        return (state.pos[:, :nd], state.vel[:, :nd], state.running[:, :nd],
                state.pos[:, nd:], state.vel[:, nd:], state.running[:, nd:])

    def _nearest(self, dp: torch.Tensor, ip: torch.Tensor, irun: torch.Tensor):
        """Index (B, n_def) of each defender's nearest running intruder and whether any."""
        d = _norm(ip[:, None] - dp[:, :, None])  # (B, nd, M)
        d = torch.where(irun[:, None], d, torch.full_like(d, torch.inf))
        return d.argmin(-1), irun.any(-1, keepdim=True).expand(-1, self.nd)

    def _velocity_control(self, v_des: torch.Tensor, vel: torch.Tensor,
                          a_limit: float) -> torch.Tensor:
        return clip_norm((v_des - vel) / self.cfg.dt, a_limit)


class Static(Scripted):
    """Defenders stand still: every action value 0."""

    def __call__(self, state, obs):
        b = state.pos.shape[0]
        return torch.zeros(b, self.nd, 5, device=state.pos.device, dtype=state.pos.dtype)


class Drift(Scripted):
    """The paper's inefficient defenders: toward the nearest running intruder, with
    acceleration and speed limited to ``a_limit`` and ``v_limit`` (paper: 1 and 1) by
    velocity control; they brake to rest when no intruder runs."""

    def __init__(self, scene_cfg: SceneConfig, a_limit: float = 1.0, v_limit: float = 1.0):
        super().__init__(scene_cfg)
        self.a_limit, self.v_limit = a_limit, v_limit

    def __call__(self, state, obs):
        dp, dv, _, ip, _, irun = self._split(state)
        idx, any_run = self._nearest(dp, ip, irun)
        target = ip.gather(1, idx[..., None].expand(-1, -1, 2))
        v_des = unit(target - dp) * self.v_limit * any_run[..., None]
        acc = self._velocity_control(v_des, dv, min(self.a_limit, self.cfg.def_a_max))
        return accel_to_action(acc, self.cfg.def_a_max)


class Greedy(Scripted):
    """Each defender chases its nearest running intruder: full speed toward the lead
    intercept point (constant-velocity prediction of the intruder, pursuer at v_max),
    by velocity control at full acceleration. No coordination, no collision avoidance."""

    def __call__(self, state, obs):
        cfg = self.cfg
        dp, dv, _, ip, iv, irun = self._split(state)
        idx, any_run = self._nearest(dp, ip, irun)
        g = idx[..., None].expand(-1, -1, 2)
        tp, tv = ip.gather(1, g), iv.gather(1, g)
        r = tp - dp
        t = lead_time(r, tv, cfg.def_v_max)
        v_des = unit(r + tv * t[..., None]) * cfg.def_v_max * any_run[..., None]
        acc = self._velocity_control(v_des, dv, cfg.def_a_max)
        return accel_to_action(acc, cfg.def_a_max)
