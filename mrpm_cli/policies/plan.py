"""Plan-level actions (``net.action: plan``): an actor chooses, per defender, an intruder
and a mode, and ``assign``'s controller flies that choice.

The actor's outputs are logits over ``n_int * n_modes`` classes, class ``p * n_modes + m``
= the intruder at place p of the network inputs (nearest first with ``sort_intruders``,
``ObservationFeatures.intruder_ranks``) in mode m, where the modes are pursue now (m = 0)
and hold on the intruder's line at ``hold_radii[m - 1]`` and strike (the hold radii of the
case's ``assign``, ``presets/scripted/<case>.yaml``). Intruders that no longer run are
never chosen. The command is ``Assign.fly(state, target, hold_radius)``: the controller
alone, its aim point, hold and strike, and separation, without plan enumeration or
scoring. With ``net.decision_every`` k > 1 a choice is held for k steps (new choices at
steps 0, k, 2k, ...; earlier where the held intruder is done), recalled per episode seed
as ``assign`` recalls its targets.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..config import Config, ConfigError
from .assign import Assign
from .defenders import recall
from .features import ObservationFeatures
from .intercept import accel_to_action

__all__ = ["PlanCommands"]


class PlanCommands:
    """Logits over (intruder place, mode) -> the scene's actions, by ``controller.fly``."""

    def __init__(self, controller: Assign, features: ObservationFeatures,
                 decision_every: int = 1):
        self.controller, self.features = controller, features
        self.radii = (0.0,) + tuple(controller.hold_radii)  # mode m's hold radius, 0: pursue
        self.n_int, self.n_def = features.n_int, features.n_def
        self.n_modes = len(self.radii)
        self.n_classes = self.n_int * self.n_modes
        self.decision_every = int(decision_every)
        self._memory = None  # (seeds, step, target, hold radius) of the last call

    @classmethod
    def from_config(cls, cfg: Config, features: ObservationFeatures) -> "PlanCommands | None":
        """The plan commands of ``cfg`` (its case's ``assign`` as the controller); None with
        ``net.action: accel``."""
        if cfg.net.action != "plan":
            return None
        from .scripted import scripted_for

        try:
            controller = scripted_for("assign", cfg)
        except (KeyError, ValueError) as exc:
            raise ConfigError(str(exc).strip("'\"")) from None
        return cls(controller, features, cfg.net.decision_every)

    def masked(self, logits: Tensor, x: Tensor) -> Tensor:
        """Logits (..., n_classes) with -inf on the classes of intruders that do not run,
        read from the network inputs x (..., F)."""
        run = self.features.intruder_running(x)  # (..., n_int), by input place
        per = logits.unflatten(-1, (self.n_int, self.n_modes))
        return per.masked_fill(~run[..., None], -torch.inf).flatten(-2)

    def choose(self, logits: Tensor, x: Tensor, obs: Tensor) -> tuple[Tensor, Tensor]:
        """The argmax choice per defender: logits (B, n_def, n_classes), inputs x and
        observations obs (B, n_def, ...) -> (target intruder, scene index, -1 where none
        runs; hold radius) (B, n_def)."""
        masked = self.masked(logits, x)
        k = masked.argmax(-1)
        place, mode = k // self.n_modes, k % self.n_modes
        order = self.features.intruder_ranks(obs).argsort(-1)  # place -> intruder
        target = order.gather(-1, place[..., None])[..., 0]
        target = torch.where(masked.isfinite().any(-1), target, torch.full_like(target, -1))
        radii = torch.tensor(self.radii, device=logits.device, dtype=obs.dtype)
        return target, radii[mode]

    def classes(self, target: Tensor, hold_radius: Tensor, obs: Tensor) -> Tensor:
        """A decision (target intruder by scene index, -1: none; hold radius), per defender
        (B, n_def), as class indices (B, n_def) in the inputs' order of ``obs``; -1 where
        the target is -1. A hold radius maps to the nearest of the modes' radii (pursue for
        0, or where the case's assign holds at none)."""
        rank = self.features.intruder_ranks(obs)
        place = rank.gather(-1, target.clamp(min=0)[..., None])[..., 0]
        mode = torch.zeros_like(place)
        if self.n_modes > 1:
            holds = torch.tensor(self.radii[1:], device=obs.device, dtype=hold_radius.dtype)
            nearest = (hold_radius[..., None] - holds).abs().argmin(-1) + 1
            mode = torch.where(hold_radius > 0, nearest, mode)
        return torch.where(target >= 0, place * self.n_modes + mode, torch.full_like(place, -1))

    def fly(self, state, target: Tensor, hold_radius: Tensor) -> Tensor:
        """The controller's actions (B, n_def, 5) for a choice per defender."""
        accel = self.controller.fly(state, target, hold_radius).accel
        return accel_to_action(accel, self.controller.cfg.def_a_max)

    def __call__(self, state, obs: Tensor, x: Tensor, logits: Tensor) -> Tensor:
        """The scene's actions (B, n_def, 5) for the actors' logits (B, n_def, n_classes)
        at this step (inputs x, observations obs), holding earlier choices as
        ``decision_every`` says."""
        target, hold = self.choose(logits, x, obs)
        mem = self._memory
        if (self.decision_every > 1 and mem is not None and mem[1] + 1 == state.step
                and state.step % self.decision_every != 0):
            held = recall(mem[0], mem[2], state.seeds, -1)
            held_r = recall(mem[0], mem[3], state.seeds, 0.0)
            irun = state.running[:, self.n_def:]
            keep = (held >= 0) & irun.gather(1, held.clamp(min=0))
            target = torch.where(keep, held, target)
            hold = torch.where(keep, held_r, hold)
        if self.decision_every > 1:
            self._memory = (state.seeds, state.step, target, hold)
        return self.fly(state, target, hold)
