"""Command frames: an actor's command in its defender's ego frame and the scene's
world-frame action, both ways (``net.ego_frame``, ``net.velocity_commands``).

A *frame* (..., 2) is the unit vector of the ego frame's x axis in the world frame (from
the defender to its nearest running intruder, ``features.ObservationFeatures.frame``);
with velocity commands (..., 4) it also carries the own velocity v / v_max,def.

- ``to_world``: the five action values in the ego frame -> the scene's action. The
  command (right - left, up - down), clipped to norm 1, is turned into the world frame.
  With velocity commands it is a desired velocity c v_max,def rather than an acceleration,
  and the action flies the velocity control a = clip((c v_max,def - v) / dt, a_max),
  i.e. the acceleration command clip(gain (c - v / v_max,def), 1) with gain =
  v_max,def / (dt a_max,def).
- ``to_ego``: a world-frame action -> the same command in the ego frame (how critics see
  each defender's played action).

The actor's "stop" value passes through unchanged.
"""

from __future__ import annotations

import torch

from .intercept import accel_to_action, action_command

Tensor = torch.Tensor

__all__ = ["CommandFrames", "clipped_command", "rotate"]


class CommandFrames:
    """World <-> ego conversion of actions; ``velocity_gain`` (None: acceleration
    commands) is the velocity control's gain. Both directions are the identity without a
    frame (None)."""

    def __init__(self, velocity_gain: float | None = None) -> None:
        if velocity_gain is not None and not velocity_gain > 0:
            raise ValueError("velocity commands need a positive gain")
        self.velocity_gain = velocity_gain
        self.dim = 2 if velocity_gain is None else 4  # values per frame

    def to_world(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """Ego-frame actions (..., 5) -> the scene's world-frame actions; ``frame``
        (..., 2 or 4) broadcasts against ``actions[..., 0]``."""
        if frame is None:
            return actions
        command = rotate(clipped_command(actions), frame, +1)
        if self.velocity_gain is not None:
            command = _clip_unit(self.velocity_gain * (command - frame[..., 2:4]))
        return _from_command(command, actions[..., 4])

    def to_ego(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """World-frame actions (..., 5) -> the same command in the ego frame."""
        if frame is None:
            return actions
        return _from_command(rotate(clipped_command(actions), frame, -1), actions[..., 4])

    def as_played(self, actions: Tensor, frame: Tensor | None) -> Tensor:
        """The actor's outputs (..., 5) in its own frame -> the action as played, in the
        same frame (the round trip through the world frame clips the command and applies
        velocity control)."""
        return self.to_ego(self.to_world(actions, frame), frame)


def rotate(v: Tensor, u: Tensor, direction: int) -> Tensor:
    """v (..., 2) from the frame whose x axis is the unit vector u (its first two values)
    to the world frame (+1), or from the world frame to that frame (-1)."""
    c, s = u[..., 0], u[..., 1] * direction
    return torch.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


def clipped_command(actions: Tensor) -> Tensor:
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
