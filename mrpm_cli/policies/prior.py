"""A scripted defender under the learned actors (``net.prior``; not in the paper).

With ``net.prior`` set to a scripted defender's name (``scripted.py``), the scene gets,
for every defender, the command clip_unit(c_prior + c_actor): the actor's output is a
residual on the prior's command (both commands as in ``features._command``: (right -
left, up - down), clipped to norm 1). An actor whose left/right and up/down outputs are
equal adds nothing, and the actors' last layer starts small (``PRIOR_INIT_SCALE``), so an
untrained team plays close to the prior.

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


def make_prior(net: NetConfig, scene: SceneConfig) -> Policy | None:
    """The scripted defender ``net.prior`` names, None for "none"."""
    return None if net.prior == "none" else make_scripted(net.prior, scene)


def add_residual(prior: Tensor, residual: Tensor) -> Tensor:
    """World-frame actions (..., 5) of the prior and of the actor -> the played actions
    (..., 5): the clipped sum of their commands, the actor's stop value kept."""
    return _from_command(_clip_unit(_command(prior) + _command(residual)), residual[..., 4])


def with_prior(residual_policy: Policy, prior: Policy | None,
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
        return add_residual(base, residual_policy(state, obs))

    return policy
