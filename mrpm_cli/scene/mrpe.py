"""The batched MRPE scene (SPEC §1): B episodes advance together.

Agents are ordered defenders first (``0..n_def-1``), then intruders. One ``step`` takes the
scene from t = (k-1)·Δt to k·Δt: accelerations from the state at the start of the step,
semi-implicit Euler (Eq. 1), walls, collisions swept over the whole step, damage, then
arrival. Episodes that have ended stay frozen while the rest of the batch plays on.

Layout: every public tensor is ``(B, ...)``, but it is a view of batch-last storage
(positions are stored ``(2, N, B)``, flags ``(N, B)``, observations ``(10N, n_def, B)``:
value-major, so that ``policies/features.py`` reads every value of every defender as one
contiguous slice). On the CPU, torch's kernels over the scene's tiny agent axes run 10-30x
faster with the batch innermost (benchmarks/scene.py); the kernels below work on the
batch-last tensors (``_bl`` suffix), the views cost nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .. import rng
from ..config import SceneConfig
from ..errors import ConfigError
from .geometry import cclip_norm, cnearest, cnorm, cswept_min_distance, first_argmin
from .intruders import proposed_accel, random_accel

_SPAWN_STREAM = 1 << 20  # rng streams of spawn attempts start here; step streams lie below
_MAX_SPAWN_ATTEMPTS = 1000


@dataclass(frozen=True)
class SceneState:
    """One instant of B episodes (every tensor a (B, ...) view of batch-last storage)."""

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
    """What happened during one step, for rewards, fitness and logs; (B, ...) views."""

    active: torch.Tensor  # (B,) bool, the episode was still running at the start
    def_alive: torch.Tensor  # (B, n_def) bool, defender running at the start of the step
    nearest: torch.Tensor  # (B, n_def) int64, nearest running intruder at the start (-1: none)
    intercepted_by: torch.Tensor  # (B, M) int64, defender credited with the interception (-1)
    int_damaged: torch.Tensor  # (B, M) bool, intruders damaged this step (any cause)
    arrived: torch.Tensor  # (B, M) bool, intruders that arrived this step
    def_damaged: torch.Tensor  # (B, n_def) bool, defenders damaged this step
    ended: torch.Tensor  # (B,) bool, the episode ended in this step


def _bf(x: torch.Tensor) -> torch.Tensor:
    """Batch-last (..., B) -> batch-first view (B, ...)."""
    return x.permute(x.dim() - 1, *range(x.dim() - 1))


def _bf_vec(x: torch.Tensor) -> torch.Tensor:
    """Component-first, batch-last (C, K, B) -> a (B, K, C) view: vectors (2, N, B),
    observations (10N, n_def, B)."""
    return x.permute(2, 1, 0)


def _take(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Rows ``idx`` of a (B, ...) view, in the same storage order (batch last stays last)."""
    order = sorted(range(x.dim()), key=lambda d: -x.stride(d))
    inverse = sorted(range(x.dim()), key=order.__getitem__)
    return x.index_select(0, idx).permute(order).contiguous().permute(inverse)


def select_episodes(state: SceneState, idx: torch.Tensor) -> SceneState:
    """The episodes ``idx`` of a batch, as a smaller batch in the same layout."""
    fields = {k: _take(v, idx) for k, v in state.__dict__.items() if k != "step"}
    return SceneState(**fields, step=state.step)


class MRPE:
    """The scene's rules for one SceneConfig, on one device."""

    def __init__(self, cfg: SceneConfig, device: torch.device | str = "cpu",
                 dtype: torch.dtype = torch.float32):
        self.cfg = cfg
        self.device = torch.device(device)
        self.dtype = dtype
        self.n_def, self.n_int, self.n = cfg.n_def, cfg.n_int, cfg.n_agents
        nd, n = self.n_def, self.n
        self.center = torch.tensor(cfg.center, device=self.device, dtype=dtype)
        self._center_bl = self.center[:, None, None]  # (2, 1, 1)
        # For defender i, the other agents in observation order: defenders, then intruders.
        others = [[j for j in range(n) if j != i] for i in range(nd)]
        self._others = torch.tensor(others, device=self.device, dtype=torch.long).reshape(nd, n - 1)
        eye = torch.eye(n, device=self.device, dtype=dtype)
        self._not_self = (1 - eye)[:, :, None]  # (N, N, 1)
        self._int_not_self = self._not_self[nd:]  # (M, N, 1)
        # the action values whose difference is each acceleration component: right - left, up - down
        self._slots = torch.arange(nd, device=self.device)[:, None, None]  # (n_def, 1, 1)
        self._plus = torch.tensor([3, 0], device=self.device)
        self._minus = torch.tensor([2, 1], device=self.device)
        self._v_max = torch.tensor([cfg.def_v_max] * nd + [cfg.int_v_max] * self.n_int,
                                   device=self.device, dtype=dtype)[:, None]  # (N, 1)

    # ------------------------------------------------------------------ reset
    def reset(self, seeds: torch.Tensor) -> tuple[SceneState, torch.Tensor]:
        """Spawn B episodes from their seeds; returns the state and the first observation
        (B, n_def, 10N)."""
        seeds = seeds.to(device=self.device, dtype=torch.int64)
        b, nd, dev = seeds.shape[0], self.n_def, self.device
        pos = self._spawn(seeds).permute(2, 1, 0).contiguous()  # (2, N, B)
        running = torch.ones(self.n, b, dtype=torch.bool, device=dev)
        counts = torch.zeros(nd, b, dtype=torch.int64, device=dev)
        feat = self._features(pos, torch.zeros_like(pos), running)
        state = SceneState(
            seeds=seeds, pos=_bf_vec(pos), vel=_bf_vec(torch.zeros_like(pos)), running=_bf(running),
            arrived=_bf(torch.zeros(self.n_int, b, dtype=torch.bool, device=dev)),
            ended=torch.zeros(b, dtype=torch.bool, device=dev),
            end_step=torch.full((b,), self.cfg.n_steps, dtype=torch.int64, device=dev),
            n_intercepts=_bf(counts), last_intercept=_bf(counts.clone()),
            prev_features=_bf_vec(feat), step=0)
        return state, _bf_vec(torch.cat([feat, feat]))

    def _spawn(self, seeds: torch.Tensor) -> torch.Tensor:
        """(B, N, 2): uniform distance and angle around rho_c; an agent within d_col of one
        already placed is drawn again (per episode, so batching does not change the result)."""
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
        pos = draws[0].clone()
        for k in range(1, self.n):  # agents one by one, once per reset (not a hot path)
            attempt = torch.zeros(b, dtype=torch.long, device=self.device)
            cand = draws[0][:, k]
            while True:
                clash = (torch.linalg.vector_norm(pos[:, :k] - cand[:, None], dim=-1)
                         <= cfg.d_col).any(-1)
                if not bool(clash.any()):
                    break
                attempt = attempt + clash.long()
                top = int(attempt.max())
                if top >= _MAX_SPAWN_ATTEMPTS:
                    raise ConfigError("cannot place the agents without overlap: the spawn "
                                      "rings (scene.def_spawn, scene.int_spawn) are too small "
                                      "for this many agents at scene.d_col")
                while len(draws) <= top:
                    draws.append(draw(len(draws)))
                stacked = torch.stack([d[:, k] for d in draws], dim=1)  # (B, attempts, 2)
                cand = stacked.gather(1, attempt[:, None, None].expand(b, 1, 2))[:, 0]
            pos[:, k] = cand
        return pos

    # ------------------------------------------------------------------ step
    def step(self, state: SceneState, actions: torch.Tensor
             ) -> tuple[SceneState, torch.Tensor, StepEvents]:
        """Advance every unfinished episode by one Δt.

        actions: (B, n_def, 5), (up, down, left, right, stop) in [0, 1]. Returns the new
        state, the observation (B, n_def, 10N) and the step's events.
        """
        cfg, nd, dtype = self.cfg, self.n_def, self.dtype
        step = state.step + 1
        p0 = state.pos.permute(2, 1, 0)  # (2, N, B)
        v0 = state.vel.permute(2, 1, 0)
        run0 = state.running.T  # (N, B) bool
        active = run0 & ~state.ended[None]  # agents that take part in this step
        takes_part = active.to(dtype)  # 1 for the agents that move this step

        nearest = self._nearest(p0, active[nd:])  # (n_def, B)

        # Eq. 1 for every agent; done agents (takes_part = 0) keep their position and velocity.
        acc = torch.cat([self._defender_accel(actions), self._intruder_accel(state, p0, v0,
                                                                             run0, step)], 1)
        vel = cclip_norm(v0 + acc * cfg.dt, self._v_max)
        pos = p0 + vel * cfg.dt
        inside = ((pos >= 0) & (pos <= cfg.arena)).to(dtype)  # walls: clip, zero that component
        pos = pos.clamp(0.0, cfg.arena)
        vel = vel * inside
        pos = p0 + takes_part * (pos - p0)
        vel = v0 + takes_part * (vel - v0)

        # Collisions over the whole step between agents running at its start.
        dmin = cswept_min_distance(p0, pos)  # (N, N, B)
        hit = ((dmin <= cfg.d_col).to(dtype) * takes_part[:, None] * takes_part[None]
               * self._not_self)
        int_damaged = hit[nd:].amax(1) > 0  # (M, B)
        def_damaged = hit[:nd, :nd].amax(1) > 0  # (n_def, B)
        by_def = hit[:nd, nd:]  # (n_def, M, B)
        intercepted = by_def.amax(0) > 0  # (M, B)
        far = dmin[:nd, nd:] + (1 - by_def) * 1e30
        credited = first_argmin(far, 0)  # (M, B), the nearest of the defenders that hit
        intercepted_by = torch.where(intercepted, credited, -1)

        # Arrival after damage (SPEC §1).
        in_region = cnorm(pos[:, nd:] - self._center_bl) <= cfg.region_radius
        arrived = active[nd:] & ~int_damaged & in_region

        done_now = torch.cat([def_damaged, int_damaged | arrived], 0)  # (N, B)
        running = run0 & ~done_now
        vel = vel * (~done_now).to(dtype)

        credit = (credited[None] == self._slots) \
            & intercepted[None]  # (n_def, M, B)
        n_new = credit.sum(1)  # (n_def, B)
        n_intercepts = state.n_intercepts.T + n_new
        last_intercept = torch.where(n_new > 0, step, state.last_intercept.T)

        ended_now = ~state.ended & (~running[nd:].any(0) | (step >= cfg.n_steps))
        end_step = torch.where(ended_now, step, state.end_step)

        feat = self._features(pos, vel, running)
        obs = _bf_vec(torch.cat([state.prev_features.permute(2, 1, 0), feat]))
        new = SceneState(seeds=state.seeds, pos=_bf_vec(pos), vel=_bf_vec(vel), running=_bf(running),
                         arrived=_bf(state.arrived.T | arrived), ended=state.ended | ended_now,
                         end_step=end_step, n_intercepts=_bf(n_intercepts),
                         last_intercept=_bf(last_intercept), prev_features=_bf_vec(feat),
                         step=step)
        events = StepEvents(active=~state.ended, def_alive=_bf(active[:nd]), nearest=_bf(nearest),
                            intercepted_by=_bf(intercepted_by), int_damaged=_bf(int_damaged),
                            arrived=_bf(arrived), def_damaged=_bf(def_damaged), ended=ended_now)
        return new, obs, events

    def _defender_accel(self, actions: torch.Tensor) -> torch.Tensor:
        """(B, n_def, 5) actions -> (2, n_def, B): a_max * (right - left, up - down), clipped."""
        a = actions.to(self.dtype).permute(2, 1, 0)  # (5, n_def, B)
        acc = (a.index_select(0, self._plus) - a.index_select(0, self._minus)) * self.cfg.def_a_max
        return cclip_norm(acc, self.cfg.def_a_max)

    def _intruder_accel(self, state: SceneState, p0: torch.Tensor, v0: torch.Tensor,
                        run0: torch.Tensor, step: int) -> torch.Tensor:
        if self.cfg.intruders == "random":
            return random_accel(state.seeds, step, self.cfg, self.dtype)
        return proposed_accel(p0, v0, run0.to(self.dtype), self.cfg, self._center_bl,
                              self._int_not_self)

    def _nearest(self, p: torch.Tensor, int_running: torch.Tensor) -> torch.Tensor:
        """Nearest running intruder of every defender: (n_def, B), -1 where none runs."""
        nd = self.n_def
        idx, _ = cnearest(p[:, :nd], p[:, nd:], int_running.to(self.dtype))
        return torch.where(int_running.any(0), idx, -1)

    # ------------------------------------------------------------------ observation
    def _features(self, pos: torch.Tensor, vel: torch.Tensor, running: torch.Tensor
                  ) -> torch.Tensor:
        """p_i for every defender, value-major and batch-last: (5N, n_def, B),
        [chi_i, chi_ij for j in others], chi = [rho/b_c, v/v_max_def, Run]; done agents j
        contribute zeros."""
        nd, n, dtype = self.n_def, self.n, self.dtype
        run = running.to(dtype)  # (N, B)
        kin = torch.cat([pos / self.cfg.arena, vel / self.cfg.def_v_max])  # (4, N, B)
        own = kin[:, :nd]  # (4, n_def, B)
        others = self._others.T  # (N-1, n_def)
        other_run = run[others]  # (N-1, n_def, B)
        out = torch.empty(n, 5, nd, pos.shape[-1], dtype=dtype, device=self.device)
        out[0, :4] = own
        out[0, 4] = run[:nd]
        out[1:, :4].transpose(0, 1)[:] = (kin[:, others] - own[:, None]) * other_run
        out[1:, 4] = other_run
        return out.reshape(5 * n, nd, -1)
