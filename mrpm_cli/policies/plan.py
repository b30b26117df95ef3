"""Plan-level actions (``net.action: plan``): an actor chooses, per defender, an intruder
and a mode, and an ``assign`` controller flies that choice.

The actor's outputs are logits over ``n_int * n_modes`` classes, class ``p * n_modes + m``
= the intruder at place p of the network inputs (nearest first with ``sort_intruders``,
``ObservationFeatures.intruder_ranks``) in mode m. A mode is a controller and a hold
radius: pursue now (radius 0), or hold on the intruder's line at that radius and strike.
``net.plan_modes`` says which controllers: ``assign``, the case's ``assign`` alone with
its hold radii (``presets/scripted/<case>.yaml``); ``lookahead``, the distinct
controllers of ``lookahead``'s variants (variants whose control settings are equal share
one, with the union of their hold radii), each with pursue and its hold radii, so that
every decision ``lookahead`` can make is a class. Intruders that no longer run are never
chosen. The command is ``Assign.fly(state, target, hold_radius)`` of the mode's
controller: the controller alone, its aim point, hold and strike, and separation, without
plan enumeration or scoring. With ``net.decision_every`` k > 1 a choice is held for k steps (new choices at
steps 0, k, 2k, ...; earlier where the held intruder is done), recalled per episode seed
as ``assign`` recalls its targets.
"""

from __future__ import annotations

import copy

import torch
from torch import Tensor

from ..config import Config, ConfigError
from .assign import Assign
from .defenders import recall
from .features import ObservationFeatures
from .intercept import accel_to_action

# Assign's settings its controller reads (Assign.fly / _control / _separate); the others
# (slack_cap, weights, keep_bonus, hold radii, further approach speeds) only plan.
_CONTROL = ("near_dist", "strike_time", "strike_dist", "hold_brake", "guidance",
            "guidance_gain", "idle", "guard_radius", "avoid_dist", "avoid_horizon",
            "avoid_gain", "leg_iters")

__all__ = ["PlanCommands"]


class PlanCommands:
    """Logits over (intruder place, mode) -> the scene's actions, by the mode's controller."""

    def __init__(self, controllers: list[Assign], features: ObservationFeatures,
                 decision_every: int = 1, variant_controller=(0,)):
        """``controllers``: ``Assign`` controllers, each with its modes (pursue and its
        ``hold_radii``); ``variant_controller[v]``: the controller of teacher variant v
        (``classes``)."""
        self.controllers = list(controllers)
        self.controller = self.controllers[0]
        self.modes = [(c, r) for c, ctl in enumerate(self.controllers)
                      for r in (0.0,) + tuple(ctl.hold_radii)]  # (controller, hold radius)
        self.radii = tuple(r for _, r in self.modes)
        self.variant_controller = tuple(variant_controller)
        self.features = features
        self.n_int, self.n_def = features.n_int, features.n_def
        self.n_modes = len(self.modes)
        self.n_classes = self.n_int * self.n_modes
        self.decision_every = int(decision_every)
        self._memory = None  # (seeds, step, target, mode) of the last call

    @classmethod
    def from_config(cls, cfg: Config, features: ObservationFeatures) -> "PlanCommands | None":
        """The plan commands of ``cfg`` (``net.plan_modes``' controllers); None with
        ``net.action: accel``."""
        if cfg.net.action != "plan":
            return None
        from .settings import load_settings

        settings = load_settings(cfg)
        chosen = ([{**settings["assign"], **v} for v in settings["lookahead"]["variants"]]
                  if cfg.net.plan_modes == "lookahead" else [settings["assign"]])
        try:  # controllers only: no plans, so any team sizes
            variants = [Assign(cfg.scene, **v, controller_only=True) for v in chosen]
        except (TypeError, ValueError) as exc:
            raise ConfigError(str(exc).strip("'\"")) from None
        keys, radii, of_variant = [], [], []
        for v in variants:
            key = (v.approach_speeds[0],) + tuple(getattr(v, k) for k in _CONTROL)
            if key not in keys:
                keys.append(key)
                radii.append(set())
            of_variant.append(keys.index(key))
            radii[keys.index(key)] |= set(v.hold_radii)
        controllers = []
        for c, key in enumerate(keys):
            v = variants[of_variant.index(c)]
            twin = copy.copy(v)
            twin.hold_radii = tuple(sorted(radii[c]))
            controllers.append(twin)
        return cls(controllers, features, cfg.net.decision_every, of_variant)

    def masked(self, logits: Tensor, x: Tensor) -> Tensor:
        """Logits (..., n_classes) with -inf on the classes of intruders that do not run,
        read from the network inputs x (..., F)."""
        run = self.features.intruder_running(x)  # (..., n_int), by input place
        per = logits.unflatten(-1, (self.n_int, self.n_modes))
        return per.masked_fill(~run[..., None], -torch.inf).flatten(-2)

    def choose(self, logits: Tensor, x: Tensor, obs: Tensor) -> tuple[Tensor, Tensor]:
        """The argmax choice per defender: logits (B, n_def, n_classes), inputs x and
        observations obs (B, n_def, ...) -> (target intruder, scene index, -1 where none
        runs; mode index) (B, n_def)."""
        masked = self.masked(logits, x)
        return self.decode(masked.argmax(-1), masked.isfinite().any(-1), obs)

    def decode(self, k: Tensor, any_open: Tensor, obs: Tensor) -> tuple[Tensor, Tensor]:
        """Class indices k (B, n_def) -> (target intruder by scene index, -1 where
        ``any_open`` is False: no intruder runs; mode index) (B, n_def)."""
        place, mode = k // self.n_modes, k % self.n_modes
        order = self.features.intruder_ranks(obs).argsort(-1)  # place -> intruder
        target = order.gather(-1, place[..., None])[..., 0]
        return torch.where(any_open, target, torch.full_like(target, -1)), mode

    def classes(self, target: Tensor, hold_radius: Tensor, obs: Tensor,
                variant: Tensor | None = None) -> Tensor:
        """A decision of teacher variant ``variant`` (B,) (None: variant 0; target intruder
        by scene index, -1: none; hold radius), per defender (B, n_def), as class indices
        (B, n_def) in the inputs' order of ``obs``; -1 where the target is -1. The mode:
        the variant's controller, pursue for hold radius 0, else the nearest of that
        controller's hold radii (pursue where it holds at none)."""
        rank = self.features.intruder_ranks(obs)
        place = rank.gather(-1, target.clamp(min=0)[..., None])[..., 0]
        if variant is None or len(self.variant_controller) == 1:  # one controller: assign's
            variant = torch.zeros(target.shape[0], dtype=torch.long, device=target.device)
        ctl = torch.tensor(self.variant_controller, device=target.device)[variant][:, None]
        mode_ctl = torch.tensor([c for c, _ in self.modes], device=target.device)
        mode_r = torch.tensor(self.radii, device=target.device, dtype=hold_radius.dtype)
        # per mode: a match of controller, and the distance of its radius (pursue: only 0)
        same = mode_ctl == ctl[..., None]  # (B, 1, M): the variant's controller's modes
        hold = (hold_radius > 0) & (same & (mode_r > 0)).any(-1)  # (B, n_def)
        fit = same & ((mode_r > 0) == hold[..., None])  # its pursue, or its hold modes
        gap = (hold_radius[..., None] - mode_r).abs()
        mode = torch.where(fit, gap, torch.full_like(gap, torch.inf)).argmin(-1)
        return torch.where(target >= 0, place * self.n_modes + mode, torch.full_like(place, -1))

    def fly(self, state, target: Tensor, mode: Tensor) -> Tensor:
        """The actions (B, n_def, 5) for a choice per defender (target, mode index): each
        defender flown by its mode's controller."""
        ctl = torch.tensor([c for c, _ in self.modes], device=mode.device)[mode]
        radius = torch.tensor(self.radii, device=mode.device, dtype=state.pos.dtype)[mode]
        accel = None
        for c in ctl.unique().tolist():
            a = self.controllers[c].fly(state, target, radius).accel
            accel = a if accel is None else torch.where((ctl == c)[..., None], a, accel)
        return accel_to_action(accel, self.controller.cfg.def_a_max)

    def __call__(self, state, obs: Tensor, x: Tensor, logits: Tensor) -> Tensor:
        """The scene's actions (B, n_def, 5) for the actors' logits (B, n_def, n_classes)
        at this step (inputs x, observations obs), holding earlier choices as
        ``decision_every`` says."""
        target, mode = self.choose(logits, x, obs)
        mem = self._memory
        if (self.decision_every > 1 and mem is not None and mem[1] + 1 == state.step
                and state.step % self.decision_every != 0):
            held = recall(mem[0], mem[2], state.seeds, -1)
            held_m = recall(mem[0], mem[3], state.seeds, 0)
            irun = state.running[:, self.n_def:]
            keep = (held >= 0) & irun.gather(1, held.clamp(min=0))
            target = torch.where(keep, held, target)
            mode = torch.where(keep, held_m, mode)
        if self.decision_every > 1:
            self._memory = (state.seeds, state.step, target, mode)
        return self.fly(state, target, mode)
