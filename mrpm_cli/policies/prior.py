"""A scripted defender under the learned actors (``net.prior``; not in the paper).

With ``net.prior`` set to a scripted defender's name (``scripted.py``), the scene gets,
for every defender, the command clip_unit(c_prior + s c_actor), s = ``net.prior_scale``:
the actor's output is a residual on the prior's command (both commands as in
``features._command``: (right - left, up - down), clipped to norm 1), and s bounds how far
it can move the prior's. An actor whose left/right and up/down outputs are equal adds
nothing, and the actors' last layer starts small (``PRIOR_INIT_SCALE``), so an untrained
team plays close to the prior.

The prior reads the scene state and may keep state between steps (``assign``'s
hysteresis), so it is called once per scene step on the whole batch during rollouts, and
the trainer stores its action with every transition (``prior`` and ``next_prior`` in the
replay buffer); gradient updates add the stored prior to the fresh actor output.
"""

from __future__ import annotations

from typing import Callable

import torch

from ..config import NetConfig, SceneConfig
from .features import _command, _clip_unit, _from_command
from .scripted import make_scripted

Tensor = torch.Tensor
Policy = Callable[[object, Tensor], Tensor]

PRIOR_INIT_SCALE = 0.1  # factor on the actors' last-layer init under a prior


class ScriptedPrior:
    """``net.prior``'s scripted defender as a scene policy, and ``add`` for the played
    actions with ``net.prior_scale``."""

    def __init__(self, policy: Policy, scale: float):
        self.policy, self.scale = policy, scale

    def __call__(self, state: object, obs: Tensor) -> Tensor:
        return self.policy(state, obs)

    def add(self, prior: Tensor, residual: Tensor) -> Tensor:
        return add_residual(prior, residual, self.scale)


def make_prior(net: NetConfig, scene: SceneConfig) -> ScriptedPrior | None:
    """The scripted defender ``net.prior`` names, None for "none"."""
    if net.prior == "none":
        return None
    return ScriptedPrior(make_scripted(net.prior, scene), net.prior_scale)


def add_residual(prior: Tensor, residual: Tensor, scale: float) -> Tensor:
    """World-frame actions (..., 5) of the prior and of the actor -> the played actions
    (..., 5): the clipped sum of the prior's command and ``scale`` times the actor's, the
    actor's stop value kept."""
    command = _clip_unit(_command(prior) + scale * _command(residual))
    return _from_command(command, residual[..., 4])


def with_prior(residual_policy: Policy, prior: ScriptedPrior | None,
               record: list[Tensor] | None = None) -> Policy:
    """``residual_policy`` played on top of ``prior`` (``residual_policy`` itself when
    ``prior`` is None). ``record``, if given, receives the prior's action (B, n_def, 5)
    of every call."""
    if prior is None:
        return residual_policy

    def policy(state: object, obs: Tensor) -> Tensor:
        with torch.no_grad():
            base = prior(state, obs)
        if record is not None:
            record.append(base)
        return prior.add(base, residual_policy(state, obs))

    return policy
