"""The batched MRPE scene (SPEC §1): B episodes advance together, every tensor ``(B, ...)``.

Agents are ordered defenders first (``0..n_def-1``), then intruders. One ``step`` takes the
scene from t = (k-1)·Δt to k·Δt: accelerations from the state at the start of the step,
semi-implicit Euler (Eq. 1), walls, collisions swept over the whole step, damage, then
arrival. Episodes that have ended stay frozen while the rest of the batch plays on.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .. import rng
from ..config import SceneConfig
from .geometry import clip_norm, nearest_index, swept_min_distance, unit
from .intruders import intruder_accel

_SPAWN_STREAM = 1 << 20  # rng streams of spawn attempts start here; step streams lie below
_MAX_SPAWN_ATTEMPTS = 1000


@dataclass(frozen=True)
class SceneState:
    """One instant of B episodes."""

    seeds: torch.Tensor  # (B,) int64, one per episode
    pos: torch.Tensor  # (B, N, 2)
    vel: torch.Tensor  # (B, N, 2)
    running: torch.Tensor  # (B, N) bool, Run_i
    arrived: torch.Tensor  # (B, M) bool, intruders that reached the region
    ended: torch.Tensor  # (B,) bool, the episode is over
    end_step: torch.Tensor  # (B,) int64, the step the episode ended in (valid once ended)
    n_intercepts: torch.Tensor  # (B, n_def) int64, interceptions credited so far
    last_intercept: torch.Tensor  # (B, n_def) int64, step of the last one (0 if none)
    prev_features: torch.Tensor  # (B, n_def, 5N), p_i^{t-1} of the observation
    step: int  # steps taken so far (the batch moves in lockstep)


@dataclass(frozen=True)
class StepEvents:
    """What happened during one step, for rewards, fitness and logs."""

    active: torch.Tensor  # (B,) bool, the episode was still running at the start
    def_alive: torch.Tensor  # (B, n_def) bool, defender running at the start of the step
    nearest: torch.Tensor  # (B, n_def) int64, nearest running intruder at the start (-1: none)
    intercepted_by: torch.Tensor  # (B, M) int64, defender credited with the interception (-1)
    int_damaged: torch.Tensor  # (B, M) bool, intruders damaged this step (any cause)
    arrived: torch.Tensor  # (B, M) bool, intruders that arrived this step
    def_damaged: torch.Tensor  # (B, n_def) bool, defenders damaged this step
    ended: torch.Tensor  # (B,) bool, the episode ended in this step


class MRPE:
    """The scene's rules for one SceneConfig, on one device."""

    def __init__(self, cfg: SceneConfig, device: torch.device | str = "cpu",
                 dtype: torch.dtype = torch.float32):
        self.cfg = cfg
        self.device = torch.device(device)
        self.dtype = dtype
        self.n_def, self.n_int, self.n = cfg.n_def, cfg.n_int, cfg.n_agents
        self.center = torch.tensor(cfg.center, device=self.device, dtype=dtype)
        n = self.n
        # For defender i, the other agents in observation order: defenders, then intruders.
        others = [[j for j in range(n) if j != i] for i in range(self.n_def)]
        self._others = torch.tensor(others, device=self.device, dtype=torch.long).reshape(
            self.n_def, n - 1)
        self._not_self = ~torch.eye(n, dtype=torch.bool, device=self.device)

    # ------------------------------------------------------------------ reset
    def reset(self, seeds: torch.Tensor) -> tuple[SceneState, torch.Tensor]:
        """Spawn B episodes from their seeds; returns the state and the first observation."""
        seeds = seeds.to(device=self.device, dtype=torch.int64)
        pos = self._spawn(seeds)
        b = seeds.shape[0]
        zeros_def = torch.zeros(b, self.n_def, dtype=torch.int64, device=self.device)
        state = SceneState(
            seeds=seeds, pos=pos, vel=torch.zeros_like(pos),
            running=torch.ones(b, self.n, dtype=torch.bool, device=self.device),
            arrived=torch.zeros(b, self.n_int, dtype=torch.bool, device=self.device),
            ended=torch.zeros(b, dtype=torch.bool, device=self.device),
            end_step=torch.full((b,), self.cfg.n_steps, dtype=torch.int64, device=self.device),
            n_intercepts=zeros_def, last_intercept=zeros_def.clone(),
            prev_features=torch.empty(0), step=0)
        features = self._features(state)
        state = _replace(state, prev_features=features)
        return state, torch.cat([features, features], dim=-1)

    def _spawn(self, seeds: torch.Tensor) -> torch.Tensor:
        """Uniform distance and angle around rho_c; an agent within d_col of one already
        placed is drawn again (per episode, so batching does not change the result)."""
        cfg, b = self.cfg, seeds.shape[0]
        r_half = cfg.arena / 2
        lo = torch.tensor([cfg.def_spawn[0]] * self.n_def + [cfg.int_spawn[0]] * self.n_int,
                          device=self.device, dtype=self.dtype) * r_half
        hi = torch.tensor([cfg.def_spawn[1]] * self.n_def + [cfg.int_spawn[1]] * self.n_int,
                          device=self.device, dtype=self.dtype) * r_half

        def draw(attempt: int) -> torch.Tensor:  # (B, N, 2) candidate positions
            u = rng.uniform(seeds, _SPAWN_STREAM + attempt, (self.n, 2), self.dtype)
            dist = lo + (hi - lo) * u[..., 0]
            ang = 2 * torch.pi * u[..., 1]
            return self.center + torch.stack([dist * torch.cos(ang), dist * torch.sin(ang)], -1)

        draws = [draw(0)]
        pos = torch.empty(b, self.n, 2, device=self.device, dtype=self.dtype)
        for k in range(self.n):  # agents one by one; at most N (a handful) per reset
            attempt = torch.zeros(b, dtype=torch.long, device=self.device)
            cand = draws[0][:, k]
            while k > 0:
                clash = (torch.linalg.vector_norm(pos[:, :k] - cand[:, None], dim=-1)
                         <= self.cfg.d_col).any(-1)
                if not bool(clash.any()):
                    break
                attempt = attempt + clash.long()
                top = int(attempt.max())
                if top >= _MAX_SPAWN_ATTEMPTS:
                    raise RuntimeError("cannot place agents without overlap; the spawn rings "
                                       "are too small for this many agents")
                while len(draws) <= top:
                    draws.append(draw(len(draws)))
                stacked = torch.stack([d[:, k] for d in draws], dim=1)  # (B, attempts, 2)
                cand = stacked.gather(1, attempt[:, None, None].expand(b, 1, 2))[:, 0]
            pos[:, k] = cand
        return pos

    # ------------------------------------------------------------------ step
    def defender_accel(self, actions: torch.Tensor) -> torch.Tensor:
        """(B, n_def, 5) actions (up, down, left, right, stop) in [0, 1] -> (B, n_def, 2)."""
        a = actions.to(self.dtype)
        acc = torch.stack([a[..., 3] - a[..., 2], a[..., 0] - a[..., 1]], dim=-1)
        return clip_norm(acc * self.cfg.def_a_max, self.cfg.def_a_max)

    def step(self, state: SceneState, actions: torch.Tensor
             ) -> tuple[SceneState, torch.Tensor, StepEvents]:
        """Advance every unfinished episode by one Δt. ``actions``: (B, n_def, 5)."""
        cfg, nd = self.cfg, self.n_def
        step = state.step + 1
        active = state.running & ~state.ended[:, None]  # (B, N) agents that take part
        nearest = nearest_index(state.pos[:, :nd], state.pos[:, nd:], active[:, nd:])

        # Eq. 1: accelerations, velocities, positions; done agents do not move.
        acc = torch.cat([self.defender_accel(actions),
                         intruder_accel(state, cfg, self.center, step)], dim=1)
        v_max = torch.tensor([cfg.def_v_max] * nd + [cfg.int_v_max] * self.n_int,
                             device=self.device, dtype=self.dtype)[None, :, None]
        vel = clip_norm(state.vel + acc * cfg.dt, v_max)
        pos = state.pos + vel * cfg.dt
        out = (pos < 0) | (pos > cfg.arena)  # walls: clip, zero the pushing component
        pos = pos.clamp(0.0, cfg.arena)
        vel = torch.where(out, torch.zeros_like(vel), vel)
        moving = active[..., None]
        pos = torch.where(moving, pos, state.pos)
        vel = torch.where(moving, vel, state.vel)

        # Collisions over the whole step, between agents running at its start.
        dmin = swept_min_distance(state.pos, pos)  # (B, N, N)
        pair = active[:, :, None] & active[:, None, :] & self._not_self
        hit = (dmin <= cfg.d_col) & pair
        int_damaged = hit[:, nd:, :].any(-1)  # (B, M)
        def_damaged = hit[:, :nd, :nd].any(-1)  # (B, n_def)
        by_def = hit[:, :nd, nd:]  # (B, n_def, M)
        intercepted = by_def.any(1)
        far = torch.where(by_def, dmin[:, :nd, nd:], torch.full_like(dmin[:, :nd, nd:], torch.inf))
        intercepted_by = torch.where(intercepted, far.argmin(1), torch.full_like(far[:, 0], -1,
                                                                                 dtype=torch.long))
        # Arrival after damage (SPEC §1).
        in_region = torch.linalg.vector_norm(pos[:, nd:] - self.center, dim=-1) <= cfg.region_radius
        arrived = active[:, nd:] & ~int_damaged & in_region

        done_now = torch.cat([def_damaged, int_damaged | arrived], dim=1)
        running = state.running & ~done_now
        vel = torch.where(done_now[..., None], torch.zeros_like(vel), vel)

        credit = torch.nn.functional.one_hot(intercepted_by.clamp(min=0), nd).bool() \
            & intercepted[..., None]  # (B, M, n_def)
        n_new = credit.sum(1)  # (B, n_def)
        n_intercepts = state.n_intercepts + n_new
        last_intercept = torch.where(n_new > 0, torch.full_like(n_new, step), state.last_intercept)

        ended_now = ~state.ended & (~running[:, nd:].any(-1) | (step >= cfg.n_steps))
        ended = state.ended | ended_now
        end_step = torch.where(ended_now, torch.full_like(state.end_step, step), state.end_step)

        new = SceneState(seeds=state.seeds, pos=pos, vel=vel, running=running,
                         arrived=state.arrived | arrived, ended=ended, end_step=end_step,
                         n_intercepts=n_intercepts, last_intercept=last_intercept,
                         prev_features=state.prev_features, step=step)
        features = self._features(new)
        obs = torch.cat([state.prev_features, features], dim=-1)
        new = _replace(new, prev_features=features)
        events = StepEvents(active=~state.ended, def_alive=active[:, :nd], nearest=nearest,
                            intercepted_by=intercepted_by, int_damaged=int_damaged,
                            arrived=arrived, def_damaged=def_damaged, ended=ended_now)
        return new, obs, events

    # ------------------------------------------------------------------ observation
    def _features(self, state: SceneState) -> torch.Tensor:
        """p_i for every defender: (B, n_def, 5N), [chi_i, chi_ij for j in others]."""
        cfg, nd = self.cfg, self.n_def
        run = state.running.to(self.dtype)[..., None]  # (B, N, 1)
        kin = torch.cat([state.pos / cfg.arena, state.vel / cfg.def_v_max], dim=-1)  # (B, N, 4)
        own = kin[:, :nd]  # (B, n_def, 4)
        other = kin[:, self._others]  # (B, n_def, N-1, 4)
        other_run = run[:, self._others]  # (B, n_def, N-1, 1)
        rel = (other - own[:, :, None]) * other_run  # done agents contribute zeros
        chi_i = torch.cat([own, run[:, :nd]], dim=-1)
        chi_ij = torch.cat([rel, other_run], dim=-1).flatten(2)
        return torch.cat([chi_i, chi_ij], dim=-1)


def _replace(state: SceneState, **changes) -> SceneState:
    return SceneState(**{**state.__dict__, **changes})
