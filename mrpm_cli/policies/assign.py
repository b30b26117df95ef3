"""``assign``: the strongest hand-made defender team, batched over episodes.

Every step it enumerates every ordered split of the intruders into one chain per defender
(a defender intercepts its chain in order), and for each chain's first leg a mode (pursue
now, or hold on the intruder's line at a given radius and strike when it comes, which
leaves the defender slow and able to turn toward its next intruder); it predicts every
chain's intercept times with a kinematic model of both sides, scores each plan by its
worst urgency slack (the intruder's predicted arrival time minus its predicted
interception time) and its makespan, and flies the best plan's first legs. A predictive
separation term keeps defenders clear of each other. The model is in ``Assign``'s
docstring; the intercept-time geometry in ``intercept.py``.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass

import torch

from ..config import SceneConfig
from ..scene.geometry import clip_norm, cnorm, norm2 as _norm, unit
from .defenders import Scripted, recall
from .teachers import refuse_in_learned_play
from .intercept import (BIG as _BIG, accel_to_action, cdot, cunit, dot as _dot, fill as _fill,
                        intercept_time, intercept_time_cf, select)

__all__ = ["Assign", "Decision"]


@dataclass(frozen=True)
class Decision:
    """What ``assign`` decides for each defender at one step, (B, n_def, ...): the intruder
    it goes for (-1: none running), the hold radius of its mode (0: pursue now; > 0: hold
    on the target's line at that radius from the centre, then strike) and the acceleration
    it flies (B, n_def, 2), before the scene's clip to a_max."""

    target: torch.Tensor
    hold_radius: torch.Tensor
    accel: torch.Tensor


def _sequence_tree(m: int, max_len: int):
    """Every ordered sequence of distinct intruders of length 0..max_len, level by level.

    Returns (levels, index, elems): ``levels[k]`` = (parent ids within level k-1, last
    intruder) for the sequences of length k (k >= 1); ``index`` maps a sequence (tuple)
    to its flat id (level 0 first, then level 1, ...); ``elems`` (S, max_len) the
    intruders of each flat sequence, padded with -1."""
    seqs = [[()]]
    levels = [None]
    for k in range(1, max_len + 1):
        prev = {s: i for i, s in enumerate(seqs[-1])}
        cur, parent, last = [], [], []
        for s in seqs[-1]:
            for j in range(m):
                if j not in s:
                    cur.append(s + (j,))
                    parent.append(prev[s])
                    last.append(j)
        seqs.append(cur)
        levels.append((parent, last))
    flat = [s for level in seqs for s in level]
    index = {s: i for i, s in enumerate(flat)}
    elems = [list(s) + [-1] * (max_len - len(s)) for s in flat]
    return levels, index, elems


def _plans(n_def: int, m: int, min_part: int):
    """Every ordered split of the m intruders into n_def chains (each chain at least
    ``min_part`` long): a list of n_def-tuples of sequences."""
    out = []
    for perm in itertools.permutations(range(m)):
        for cuts in itertools.combinations_with_replacement(range(m + 1), n_def - 1):
            bounds = (0,) + cuts + (m,)
            parts = [perm[bounds[d]:bounds[d + 1]] for d in range(n_def)]
            if min(len(p) for p in parts) >= min_part:
                out.append(tuple(parts))
    return out


class Assign(Scripted):
    """Coordinated defenders: plan enumeration over intercept chains, re-planned every step.

    Model (all times from now):

    - Intruder j is predicted to fly straight at the region at its top speed u = v_max,int,
      starting ``(u - v_r)^2 / (2 a_max,int)`` behind its position (the distance it loses
      while accelerating from its current radial speed v_r). Its predicted arrival time
      A_j is when that point reaches the region's edge.
    - A defender starting at P with velocity w and cruising at speed s needs the time tau
      with |x_j(t0 + tau) - P| = s tau - |s d - w|^2 / (2 a_max) (d the direction of the
      intercept point): the cruise minus the distance lost turning / changing speed; exact
      for straight-line accelerations. After an interception the defender goes on from the
      intercept point with velocity s d. (``plan_coast_iters`` > 0 adds the bound that the
      coasting miss must be coverable by 0.5 a_max tau^2; it made plans worse, off.)
    - A plan gives each defender a chain of at most ``max_chain`` intruders (default
      ceil(n_int / n_def)); every ordered split of the intruders is enumerated as a tensor
      dimension (2v3: 12 plans, 3v5: 360). The chain's first leg has a mode: pursue at
      once at one of ``approach_speeds``, or *hold*: wait at rest on the intruder's line
      ``hold_radius`` from the centre (one of ``hold_radii``, if the defender can be there
      in time), strike when it comes (``strike_time``), and leave from rest, which turns
      far more cheaply toward the chain's next intruder than a full-speed pass (turning
      radius v^2/a = 36 at top speed). Later legs pursue at v_max. Each chain keeps its
      best mode by its own score.
    - The slack of intruder j is A_j - (its interception time); a plan's score is
      ``min(worst slack, slack_cap) - makespan_weight * makespan - total_weight * sum of
      interception times`` (+ ``keep_bonus`` if every defender keeps its previous target),
      and the best plan is flown.

    Control: the time-to-go t_go is the larger of the model's leg time and the first time
    the coasting miss r + (u - v) t is coverable by a_max alone (0.5 a_max t^2); the aim
    point is r + u t_go with the model's intruder velocity far away and the measured one
    within ``near_dist``. ``guidance="pursuit"``: velocity control toward aim / t_go;
    ``"zem"``: a = N (aim - v t_go) / t_go^2 (zero-effort-miss, N = ``guidance_gain``), the
    rest of the a_max budget spent toward the aim up to the leg's cruise speed. Holding:
    velocity control to the hold point with braking ``hold_brake * a_max``, until the target
    is within ``strike_dist`` or inside the hold radius. A defender with no running intruder
    in its chain (``idle="chase"``) backs up on the running intruder it reaches first, or
    (``"guard"``) parks ``guard_radius`` from the centre toward the most urgent intruder.
    Separation: for each pair of defenders the closest approach within ``avoid_horizon`` s
    (with this step's intended accelerations) is predicted; below ``avoid_dist`` each adds
    ``avoid_gain * a_max * danger`` away from the other (danger in [0, 1], 1 at contact),
    and the sum is clipped to a_max.

    Defaults were tuned on training seeds 0..999 (episode_seeds(0, 1000)) of 2v3 and 3v5.
    """

    def __init__(self, scene_cfg: SceneConfig, slack_cap: float = 4.0,
                 makespan_weight: float = 0.2, total_weight: float = 0.0,
                 keep_bonus: float = 0.0, near_dist: float = 25.0,
                 approach_speeds: tuple[float, ...] | float = (12.0,),
                 hold_radii: tuple[float, ...] | float = (25.0, 40.0, 55.0),
                 strike_time: float = 0.0, strike_dist: float = 17.0, hold_brake: float = 0.8,
                 guidance: str = "pursuit", guidance_gain: float = 3.0,
                 idle: str = "chase", guard_radius: float = 20.0,
                 avoid_dist: float = 6.0, avoid_horizon: float = 1.0, avoid_gain: float = 3.0,
                 plan_coast_iters: int = 0, leg_iters: int = 2, max_chain: int | None = None,
                 max_plans: int = 20000, controller_only: bool = False):
        """``controller_only``: no plans are enumerated (any team sizes); only ``fly``
        works, the controller of a plan-level action."""
        super().__init__(scene_cfg)
        self.controller_only = bool(controller_only)
        self.plan_coast_iters = int(plan_coast_iters)
        self.leg_iters = int(leg_iters)
        if guidance not in ("zem", "pursuit"):
            raise ValueError(f"assign: guidance must be 'zem' or 'pursuit', not {guidance!r}")
        if idle not in ("chase", "guard"):
            raise ValueError(f"assign: idle must be 'chase' or 'guard', not {idle!r}")
        if isinstance(approach_speeds, (int, float)):
            approach_speeds = (float(approach_speeds),)
        self.slack_cap = slack_cap
        self.makespan_weight = makespan_weight
        self.total_weight = total_weight
        self.keep_bonus = keep_bonus
        self.near_dist = near_dist
        self.approach_speeds = tuple(min(float(v), scene_cfg.def_v_max) for v in approach_speeds)
        if isinstance(hold_radii, (int, float)):
            hold_radii = (float(hold_radii),)
        self.hold_radii = tuple(float(h) for h in hold_radii)
        # Every mode's first leg cruises at one speed: the plan computes that leg once.
        self._one_speed = len(set(self.approach_speeds)
                              | ({scene_cfg.def_v_max} if self.hold_radii else set())) == 1
        self.strike_time = strike_time
        self.strike_dist = strike_dist
        self.hold_brake = hold_brake
        self.guidance = guidance
        self.guidance_gain = guidance_gain
        self.idle = idle
        self.guard_radius = guard_radius
        self.avoid_dist = avoid_dist
        self.avoid_horizon = avoid_horizon
        self.avoid_gain = avoid_gain
        nd, m = self.nd, self.m
        if self.controller_only:  # fly alone: tables of one empty plan
            self._levels, self._plan_seq, self._n_seq = [None], [[0] * nd], 1
        else:
            self._enumerate(nd, m, max_chain, max_plans)
        self._cache: dict = {}
        self._memory = None  # (seeds, step, targets) of the last call, for hysteresis
        self.last_worst_slack = None  # diagnostics: the flown plan's predicted worst slack
        self.last_hold_radius = None  # diagnostics: the flown first legs' hold radii


    def _enumerate(self, nd: int, m: int, max_chain: int | None, max_plans: int) -> None:
        """The plans: every ordered split of the intruders into chains (module docstring)."""
        scene_cfg = self.cfg
        # Every defender's chain holds at least one intruder (when there are enough): a
        # defender is idle only once its chain's intruders are all done.
        min_part = 1 if m >= nd else 0
        n_plans = math.factorial(m) * math.comb(m - 1 if min_part else m + nd - 1, nd - 1)
        if n_plans > max_plans:
            raise ValueError(f"assign: case {scene_cfg.case} has {n_plans} plans, more than "
                             f"max_plans={max_plans}")
        if max_chain is None:  # balanced chains: 2 in 2v3 and 3v5
            max_chain = max(1, math.ceil(m / nd))
        if max_chain * nd < m:
            raise ValueError(f"assign: max_chain={max_chain} cannot cover {m} intruders "
                             f"with {nd} defenders")
        self._max_len = min(m - (nd - 1) * min_part, int(max_chain))
        levels, index, elems = _sequence_tree(m, self._max_len)
        plans = [p for p in _plans(nd, m, min_part) if max(len(c) for c in p) <= self._max_len]
        self._levels = levels
        self._plan_seq = [[index[p[d]] for d in range(nd)] for p in plans]  # (P, nd)
        self._n_seq = len(elems)

    def _tables(self, device, dtype):
        key = (device, dtype)
        if key not in self._cache:
            lv = [None] + [(torch.tensor(p, device=device), torch.tensor(j, device=device))
                           for p, j in self._levels[1:]]
            plan_seq = torch.tensor(self._plan_seq, device=device)  # (P, nd)
            plan_rows = (plan_seq + self._n_seq * torch.arange(self.nd, device=device)).T
            modes = torch.tensor([(v, 0.0) for v in self.approach_speeds]
                                 + [(self.cfg.def_v_max, h) for h in self.hold_radii],
                                 device=device, dtype=dtype)  # (n_modes, 2)
            grid = torch.logspace(math.log10(self.cfg.dt / 2), math.log10(2 * self.cfg.horizon),
                                  64, device=device, dtype=dtype)
            self._cache[key] = (lv, plan_seq, plan_rows.reshape(-1), modes, grid)
        return self._cache[key]

    # -------------------------------------------------------------- the models
    def _intruder_model(self, ip, iv, center):
        """Straight flight at the region: start point q, velocity u, arrival time A."""
        cfg = self.cfg
        u = cfg.int_v_max
        e_in = unit(center - ip)
        r0 = _norm(ip - center)
        v_r = _dot(iv, e_in)
        lag = (u - v_r).clamp(min=0) ** 2 / (2 * cfg.int_a_max)
        q = ip - e_in * lag[..., None]
        arrive = ((r0 + lag - cfg.region_radius) / u).clamp(min=0)
        return q, e_in * u, arrive

    def _leg(self, r, u, w, speed):
        """Time to intercept a target at relative position r (..., 2) with velocity u,
        starting with velocity w and cruising at ``speed`` (float or broadcastable
        tensor); and the intercept point relative to the start."""
        tau = intercept_time(r, u, w, speed, self.cfg.def_a_max, self.leg_iters)
        return tau, r + u * tau[..., None]

    def _cleg(self, r, u, w, speed, coast_iters: int = 0):
        """``_leg`` on component-first vectors (2, ...), with the optional coasting bound."""
        am = self.cfg.def_a_max
        tau = intercept_time_cf(r, u, w, speed, am, self.leg_iters)
        if coast_iters > 0:
            # The bounded-acceleration bound: the coasting miss r + (u - w) tau must be
            # coverable by a_max alone, 0.5 a_max tau^2; bisection between the cruise time
            # (where it may not hold yet) and a time where it surely holds.
            rel = u - w
            lo = tau
            sr = cnorm(rel)
            hi = torch.maximum((sr + torch.sqrt(sr * sr + 2 * am * cnorm(r))) / am, lo)
            need = 0.5 * am * lo * lo < cnorm(r + rel * lo)
            for _ in range(coast_iters):
                mid = 0.5 * (lo + hi)
                ok = 0.5 * am * mid * mid >= cnorm(r + rel * mid)
                hi = torch.where(ok, mid, hi)
                lo = torch.where(ok, lo, mid)
            tau = torch.where(need, hi, tau)
        return tau, r + u * tau

    def _coast_time(self, r, w, grid):
        """The first t on ``grid`` (refined linearly) with |r + w t| <= 0.5 a_max t^2."""
        am = self.cfg.def_a_max
        zem = r.movedim(-1, 0)[..., None] + w.movedim(-1, 0)[..., None] * grid  # (2, ..., K)
        gap = 0.5 * am * grid * grid - cnorm(zem)  # >= 0: coverable
        ok = gap >= 0
        last = torch.full_like(ok[..., 0], grid.shape[0] - 1, dtype=torch.long)
        k = torch.where(ok.any(-1), ok.to(torch.int8).argmax(-1), last)
        k0 = (k - 1).clamp(min=0)
        g1, g0 = gap.gather(-1, k[..., None])[..., 0], gap.gather(-1, k0[..., None])[..., 0]
        t1, t0 = grid[k], grid[k0]
        frac = torch.where(g1 - g0 > 1e-9, -g0 / (g1 - g0).clamp(min=1e-9),
                           torch.ones_like(g1)).clamp(0, 1)
        return torch.where(k > 0, t0 + frac * (t1 - t0), t1)

    # -------------------------------------------------------------- the plan
    def _plan(self, def_pos, def_vel, def_alive, start, velocity, arrival, running,
              prev_targets):
        """The best plan: per defender the first running intruder of its chain (B, n_def),
        -1 where the chain has none, and the index of that leg's mode (B, n_def), into
        approach_speeds then hold_radii. Tensors are laid out sequence-first, batch-last,
        (n_k, n_modes, n_def, B), vectors component-first (2, n_k, n_modes, n_def, B), so
        that the tree and plan gathers copy whole rows and every kernel runs over the
        contiguous batch (intercept.py)."""
        b = def_pos.shape[0]
        nd = self.nd
        vm, am = self.cfg.def_v_max, self.cfg.def_a_max
        levels, plan_seq, plan_rows, modes, _ = self._tables(def_pos.device, def_pos.dtype)
        n_modes = modes.shape[0]
        cruise = modes[None, :, 0, None, None]  # (1, n_modes, 1, 1): cruise speed
        hold_r = modes[None, :, 1, None, None]  # hold radius, 0: no hold
        center = self._center(def_pos)[:, None, None, None, None]  # (2, 1, 1, 1, 1)
        start_cf, vel_cf = start.permute(2, 1, 0), velocity.permute(2, 1, 0)  # (2, M, B)
        arrive_m, running_m = arrival.T, running.T  # (M, B)
        alive = def_alive.T[None, None]  # (1, 1, nd, B)
        shape0 = (1, n_modes, nd, b)
        pos = [def_pos.permute(2, 1, 0)[:, None, None].expand(2, *shape0)]
        vel = [def_vel.permute(2, 1, 0)[:, None, None].expand(2, *shape0)]
        t = [torch.zeros(shape0, device=def_pos.device, dtype=def_pos.dtype)]
        slack = [torch.full_like(t[0], _BIG)]
        # Sums of interception times only where they are scored (total_weight != 0).
        total = [torch.zeros_like(t[0])] if self.total_weight != 0 else None
        first = [torch.full(shape0, -1, device=def_pos.device, dtype=torch.long)]
        for k in range(1, self._max_len + 1):
            parent, last = levels[k]
            pos_prev, vel_prev, t_prev = pos[-1][:, parent], vel[-1][:, parent], t[-1][parent]
            first_prev = first[-1][parent]
            # intruder j = ``last`` of each sequence: (2, n_k, 1, 1, B) and (n_k, 1, 1, B)
            start_j, vel_j = start_cf[:, last][:, :, None, None], vel_cf[:, last][:, :, None, None]
            arrive_j, running_j = arrive_m[last][:, None, None], running_m[last][:, None, None]
            if k == 1 and self._one_speed:
                # Every chain's first leg, from the defenders' own state at the one cruise
                # speed of every mode: the same for every mode, computed once.
                speed = cruise[:, :1]
                tau, aim = self._cleg(start_j + vel_j * t_prev[:, :1] - pos_prev[:, :, :1], vel_j,
                                      vel_prev[:, :, :1], speed, self.plan_coast_iters)
                lead = True
            else:
                lead = first_prev < 0  # this is the chain's first running leg: the mode applies
                speed = select(lead, cruise, vm)
                tau, aim = self._cleg(start_j + vel_j * t_prev - pos_prev, vel_j, vel_prev, speed,
                                      self.plan_coast_iters)
            more = k < self._max_len  # the last level's end points and velocities go unused
            if more:
                w_new = cunit(aim) * speed
            if self.hold_radii:
                # Hold: wait at rest on the intruder's line, hold_radius from the centre,
                # and strike when it comes; feasible if the defender is there in time.
                t_hold = (cnorm(start_j - center) - hold_r) / self.cfg.int_v_max  # (n_k, nm, 1, B)
                x_rel = start_j + vel_j * t_hold - pos_prev
                # To a fixed point: (distance + turning loss) / v_max, then braking to rest.
                turn = vm * cunit(x_rel) - vel_prev
                t_ready = (cnorm(x_rel) + cdot(turn, turn) / (2 * am)) / vm
                t_ready = t_prev + t_ready + vm / (2 * am)
                hold = (hold_r > 0) & (t_hold > 0) & (t_ready <= t_hold)
                if lead is not True:
                    hold = lead & hold
                tau = select(hold, t_hold + self.strike_time - t_prev, tau)
                if more:
                    aim = select(hold, x_rel, aim)
                    w_new = w_new * (~hold).to(w_new.dtype)
            shape = (*t_prev.shape[:1], n_modes, nd, b)
            running_j = running_j.expand(shape)
            tau = tau.expand(shape)
            live = running_j.to(tau.dtype)  # the masks as products: torch.where is slow (select)
            t_new = t_prev + tau * live  # t_prev where the intruder is done
            s_new = select(running_j, arrive_j - t_new, _BIG)
            s_new = select(alive | ~running_j, s_new, -_BIG)
            if more:
                pos.append(pos_prev + aim * live)
                vel.append(select(running_j, w_new, vel_prev))
            t.append(t_new)
            slack.append(torch.minimum(slack[-1][parent], s_new))
            if total is not None:
                total.append(total[-1][parent] + t_new * live)
            first.append(torch.where((first_prev < 0) & running_j,
                                     last[:, None, None, None].expand_as(first_prev), first_prev))
        # Per sequence, the best first-leg mode by the sequence's own score (the first of
        # equals, as argmax; a loop over the few modes: argmax over a middle axis is slow).
        # (S, n_modes, nd, B) per series
        series = [torch.cat(x, 0) for x in (slack, t, total) if x is not None]
        own = series[0].clamp(max=self.slack_cap) - self.makespan_weight * series[1]
        if total is not None:
            own = own - self.total_weight * series[2]
        best_own, mode_s = own[:, 0], torch.zeros_like(first[0][0, 0]).expand_as(own[:, 0])
        chosen = [x[:, 0] for x in series]
        for j in range(1, n_modes):
            better = own[:, j] > best_own
            best_own = select(better, own[:, j], best_own)
            mode_s = torch.where(better, j, mode_s)
            chosen = [select(better, x[:, j], c) for x, c in zip(series, chosen)]
        first_s = torch.cat(first, 0)[:, 0]  # (S, nd, B): the same for every speed
        # Per sequence (S, nd, B) -> rows (k, nd * S, B): every plan gathers whole rows.
        metrics = torch.stack(chosen, 0)  # slack, time (and total) of each sequence's best mode
        k, s_count = metrics.shape[:2]
        rows = metrics.transpose(1, 2).reshape(k, nd * s_count, b)[:, plan_rows]
        rows = rows.reshape(k, nd, -1, b)  # (k, nd, P, B)
        worst = rows[0].amin(0)  # (P, B)
        makespan = rows[1].amax(0)
        score = worst.clamp(max=self.slack_cap) - self.makespan_weight * makespan
        if total is not None:
            score = score - self.total_weight * rows[2].sum(0)
        if prev_targets is not None and self.keep_bonus != 0:
            f_rows = first_s.transpose(0, 1).reshape(nd * s_count, b)[plan_rows]
            f_rows = f_rows.reshape(nd, -1, b)  # (nd, P, B)
            pt = prev_targets.T[:, None]  # (nd, 1, B)
            keep = ((f_rows == pt) | (pt < 0) | (f_rows < 0)).all(0)
            score = score + self.keep_bonus * keep.to(score.dtype)
        best = score.argmax(0)  # (B,)
        self.last_worst_slack = worst.gather(0, best[None])[0]
        seq = plan_seq[best].T  # (nd, B)
        d_idx = torch.arange(nd, device=def_pos.device)[:, None]
        b_idx = torch.arange(b, device=def_pos.device)[None]
        return first_s[seq, d_idx, b_idx].T, mode_s[seq, d_idx, b_idx].T

    # -------------------------------------------------------------- control
    def __call__(self, state, obs):
        return accel_to_action(self.decide(state).accel, self.cfg.def_a_max)

    def decide(self, state) -> Decision:
        """This step's decision per defender: its target, its mode and its acceleration.
        Re-planned every step; the previous step's targets (for ``keep_bonus``) are
        recalled per episode by its seed, so a batch that drops finished episodes, or plays
        them in another order, flies the same."""
        if self.controller_only:
            raise ValueError("assign: a controller-only assign flies given choices only")
        refuse_in_learned_play("assign")
        cfg = self.cfg
        vm, am = cfg.def_v_max, cfg.def_a_max
        dp, dv, dalive, ip, iv, irun = self._split(state)
        center = self._center(dp)
        grid = self._tables(dp.device, dp.dtype)[4]
        q, u, arrive = self._intruder_model(ip, iv, center)
        prev = None
        mem = self._memory
        if self.keep_bonus != 0 and mem is not None and mem[1] + 1 == state.step:
            mem_seeds, _, mem_targets = mem
            prev = recall(mem_seeds, mem_targets, state.seeds, -1)
            prev = torch.where(irun.gather(1, prev.clamp(min=0)), prev, torch.full_like(prev, -1))
        targets, mode = self._plan(dp, dv, dalive, q, u, arrive, irun, prev)
        self._memory = (state.seeds, state.step, targets)
        modes = self._tables(dp.device, dp.dtype)[3]
        speed, hold_r = modes[mode, 0], modes[mode, 1]
        self.last_hold_radius = hold_r  # diagnostics: (B, n_def), 0 where pursuing at once
        return self._control(state, (q, u, arrive), targets, hold_r, speed)

    def fly(self, state, target: torch.Tensor, hold_radius: torch.Tensor) -> Decision:
        """``assign``'s controller for a given choice per defender (B, n_def): the intruder
        it goes for (-1: none, then as ``idle`` says) and its mode, pursue now at the
        first of ``approach_speeds`` (hold radius 0) or hold on the intruder's line at
        ``hold_radius`` and strike; no plan enumeration, no scoring. A plan-level action
        flies through this."""
        dp, _, _, ip, iv, _ = self._split(state)
        model = self._intruder_model(ip, iv, self._center(dp))
        pursue = torch.full_like(hold_radius, self.approach_speeds[0])
        speed = torch.where(hold_radius > 0, torch.full_like(pursue, self.cfg.def_v_max), pursue)
        return self._control(state, model, target, hold_radius, speed)

    def _control(self, state, model, targets, hold_r, speed) -> Decision:
        """The command for targets, hold radii and leg cruise speeds (B, n_def) chosen, on
        the intruder model (start points, velocities, arrival times)."""
        cfg = self.cfg
        vm, am = cfg.def_v_max, cfg.def_a_max
        dp, dv, dalive, ip, iv, irun = self._split(state)
        center = self._center(dp)
        grid = self._tables(dp.device, dp.dtype)[4]
        q, u, arrive = model
        if self.idle == "chase" and not bool((targets >= 0).all()):
            # Back up: the running intruder this defender reaches first.
            tau, _ = self._leg(q[:, None] - dp[:, :, None], u[:, None], dv[:, :, None], vm)
            tau = torch.where(irun[:, None], tau, torch.full_like(tau, torch.inf))
            backup = torch.where(irun.any(-1, keepdim=True), tau.argmin(-1),
                                 torch.full_like(targets, -1))
            speed = torch.where(targets >= 0, speed, torch.full_like(speed, vm))
            hold_r = torch.where(targets >= 0, hold_r, torch.zeros_like(hold_r))
            targets = torch.where(targets >= 0, targets, backup)
        has = targets >= 0
        g = targets.clamp(min=0)[..., None].expand(-1, -1, 2)
        tq, tu, tp, tv = q.gather(1, g), u.gather(1, g), ip.gather(1, g), iv.gather(1, g)
        # Time-to-go and aim: the model's intruder far away, the measured one up close.
        r = tp - dp
        near = _norm(r, keepdim=True) < self.near_dist
        r_t = torch.where(near, r, tq - dp)
        u_t = torch.where(near, tv, tu)
        t_leg, _ = self._leg(r_t, u_t, dv, speed)
        t_go = torch.maximum(t_leg, self._coast_time(r_t, u_t - dv, grid)).clamp(min=cfg.dt)
        aim = r_t + u_t * t_go[..., None]
        if self.guidance == "zem":
            zem = aim - dv * t_go[..., None]
            a_zem = clip_norm(self.guidance_gain * zem / (t_go * t_go)[..., None], am)
            e = unit(aim)
            # Spend the spare budget toward the aim, up to the leg's cruise speed.
            spare = _fill(a_zem, e, am) - a_zem
            room = ((speed - _dot(dv, e)) / cfg.dt).clamp(min=0)
            a_chase = a_zem + clip_norm(spare, room[..., None])
        else:
            a_chase = self._velocity_control(clip_norm(aim / t_go[..., None], vm), dv, am)
        # Hold: park at rest on the target's line, hold_radius from the centre, until it
        # comes within strike_dist (or inside the hold radius).
        to_x = center + unit(tp - center) * hold_r[..., None] - dp
        dist_x = _norm(to_x, keepdim=True)
        v_hold = unit(to_x) * torch.sqrt(2 * self.hold_brake * am * dist_x).clamp(max=vm)
        holding = ((hold_r > 0) & (_norm(r) > self.strike_dist)
                   & (_norm(tp - center) > hold_r))[..., None]
        a_chase = torch.where(holding, self._velocity_control(v_hold, dv, am), a_chase)
        # Guard: park between the region and the most urgent running intruder.
        urgent = torch.where(irun, arrive, torch.full_like(arrive, torch.inf)).argmin(-1)
        up = ip.gather(1, urgent[:, None, None].expand(-1, 1, 2))  # (B, 1, 2)
        guard = center + unit(up - center) * self.guard_radius
        to_g = guard - dp
        dist_g = _norm(to_g, keepdim=True)
        v_guard = unit(to_g) * torch.minimum(torch.sqrt(2 * am * dist_g), torch.full_like(
            dist_g, vm)) * irun.any(-1)[:, None, None]
        acc = torch.where(has[..., None], a_chase, self._velocity_control(v_guard, dv, am))
        acc = self._separate(acc, dp, dv, dalive)
        return Decision(target=targets, hold_radius=hold_r, accel=acc)

    def simulation_copy(self, seed_map) -> "Assign":
        """A copy that plays a simulated continuation of this one's episodes, whose seeds
        are ``seed_map(seeds)``: it recalls this one's previous targets under the mapped
        seeds, and leaves this one's memory as it is."""
        twin = copy.copy(self)
        if self._memory is not None:
            seeds, step, targets = self._memory
            twin._memory = (seed_map(seeds), step, targets)
        return twin

    def _separate(self, acc, dp, dv, dalive):
        cfg = self.cfg
        nd = self.nd
        if nd < 2:
            return acc
        v_next = clip_norm(dv + acc * cfg.dt, cfg.def_v_max)
        r = dp[:, None] - dp[:, :, None]  # (B, i, k, 2): p_k - p_i
        w = v_next[:, None] - v_next[:, :, None]
        ww = _dot(w, w)
        ts = torch.where(ww > 1e-12, -_dot(r, w) / ww.clamp(min=1e-12), torch.zeros_like(ww))
        ts = ts.clamp(0, self.avoid_horizon)
        close = r + w * ts[..., None]
        dist = _norm(close)
        danger = ((self.avoid_dist - dist) / (self.avoid_dist - cfg.d_col)).clamp(0, 1)
        pair = dalive[:, :, None] & dalive[:, None, :] & ~torch.eye(
            nd, dtype=torch.bool, device=dp.device)
        danger = torch.where(pair, danger, torch.zeros_like(danger))
        # Away from the other at closest approach; head-on, sideways (opposite per pair).
        perp = torch.stack([-w[..., 1], w[..., 0]], -1)
        away = torch.where((dist > 1e-6)[..., None], -unit(close), unit(perp))
        push = (danger[..., None] * away).sum(2)
        return clip_norm(acc + self.avoid_gain * cfg.def_a_max * push, cfg.def_a_max)
