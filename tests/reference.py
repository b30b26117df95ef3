"""An independent one-episode reference of SPEC.md §1-3, in plain Python and numpy (float64).

Written from SPEC.md, not from the batched code: loops over agents, one rule per block.
Only the spawn positions come from outside (the batched env's reset), so that the two
implementations start from the same positions; everything after that is recomputed here.

Agents are indexed defenders first (0..n_def-1), then intruders (n_def..N-1).
Steps are numbered k = 1..n_steps; step k takes the scene from (k-1)·dt to k·dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

VARIANT_TERMS = {
    "full": ("usual", "change", "revised"),
    "u": ("usual", "sharp"),
    "ur": ("usual", "revised"),
    "uc": ("usual", "change"),
}


# ---------------------------------------------------------------- small vector helpers

def norm(v) -> float:
    return math.hypot(float(v[0]), float(v[1]))


def unit(v) -> np.ndarray:
    """The unit of a zero vector is zero (SPEC §1)."""
    n = norm(v)
    if n <= 1e-12:
        return np.zeros(2)
    return np.asarray(v, dtype=float) / n


def clip_norm(v, limit: float) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = norm(v)
    if n > limit:
        return v * (limit / n)
    return v.copy()


def min_distance_during_step(pi0, pi1, pj0, pj1) -> float:
    """Minimum of |rho_ij(s)| for s in [0, 1], rho_ij moving on a straight line from its
    value at the start of the step to its value at the end."""
    r0 = np.asarray(pj0, float) - np.asarray(pi0, float)
    r1 = np.asarray(pj1, float) - np.asarray(pi1, float)
    d = r1 - r0
    dd = float(d @ d)
    if dd == 0.0:
        return norm(r0)
    s = -float(r0 @ d) / dd  # stationary point of |r0 + s d|^2
    s = min(1.0, max(0.0, s))
    return norm(r0 + s * d)


# ---------------------------------------------------------------- per-step record

@dataclass
class Events:
    nearest: list[int]  # per defender: nearest running intruder at the start (0-based, -1)
    intercepted_by: list[int]  # per intruder: credited defender, -1
    int_damaged: list[bool]
    arrived: list[bool]
    def_damaged: list[bool]
    def_alive: list[bool]  # defender running at the start of the step
    ended: bool


@dataclass
class Outcome:
    success: bool
    damaged: int
    arrived: int
    surviving: int
    t_c: float
    end_step: int
    F_T: float
    F_m: list[float]
    terms: dict[str, np.ndarray]  # each (K, n_def), K = end_step
    R_T: dict[str, float]  # per variant, sum over steps and defenders


@dataclass
class RefEpisode:
    """One episode. ``scene`` and ``reward`` are the config dataclasses (read as plain
    numbers only); ``init_pos`` (N, 2) are the spawn positions."""

    scene: object
    reward: object
    init_pos: np.ndarray
    pos: np.ndarray = field(init=False)
    vel: np.ndarray = field(init=False)
    running: list = field(init=False)
    arrived: list = field(init=False)
    k: int = field(init=False, default=0)
    ended: bool = field(init=False, default=False)
    end_step: int | None = field(init=False, default=None)

    def __post_init__(self):
        s = self.scene
        self.nd, self.m = s.n_def, s.n_int
        self.n = self.nd + self.m
        self.n_steps = int(round(s.horizon / s.dt))
        self.c = np.array(s.center, dtype=float)
        self.pos = np.array(self.init_pos, dtype=float).reshape(self.n, 2).copy()
        self.vel = np.zeros((self.n, 2))  # all agents start at rest
        self.running = [True] * self.n
        self.arrived = [False] * self.m
        self.n_icpt = [0] * self.nd
        self.last_icpt_step = [None] * self.nd
        self.prev_p = self.features()  # p^{-1} = p^0
        self.usual: list[list[float]] = []  # per step, per defender
        self.sharp: list[list[float]] = []  # S_v (a)-(c) per step, per defender
        self.mask: list[list[bool]] = []
        self.events: list[Events] = []

    # ---------------------------------------------------------------- helpers
    def is_def(self, j: int) -> bool:
        return j < self.nd

    def v_max(self, j: int) -> float:
        return self.scene.def_v_max if self.is_def(j) else self.scene.int_v_max

    def a_max(self, j: int) -> float:
        return self.scene.def_a_max if self.is_def(j) else self.scene.int_a_max

    def nearest_running_intruder(self, i: int) -> int:
        """Index (0..M-1) of defender i's nearest running intruder, -1 if none."""
        best, best_d = -1, math.inf
        for q in range(self.m):
            j = self.nd + q
            if self.running[j]:
                d = norm(self.pos[j] - self.pos[i])
                if d < best_d:
                    best, best_d = q, d
        return best

    # ---------------------------------------------------------------- observation
    def features(self) -> np.ndarray:
        """p_i for every defender: (n_def, 5N)."""
        s = self.scene
        out = np.zeros((self.nd, 5 * self.n))
        for i in range(self.nd):
            row = [self.pos[i][0] / s.arena, self.pos[i][1] / s.arena,
                   self.vel[i][0] / s.def_v_max, self.vel[i][1] / s.def_v_max,
                   1.0 if self.running[i] else 0.0]
            others = [j for j in range(self.nd) if j != i] + list(range(self.nd, self.n))
            for j in others:
                if self.running[j]:
                    rho = self.pos[j] - self.pos[i]
                    vij = self.vel[j] - self.vel[i]
                    row += [rho[0] / s.arena, rho[1] / s.arena,
                            vij[0] / s.def_v_max, vij[1] / s.def_v_max, 1.0]
                else:
                    row += [0.0, 0.0, 0.0, 0.0, 0.0]
            out[i] = row
        return out

    def observation(self) -> np.ndarray:
        """o_i^t = [p_i^{t-1}, p_i^t]: (n_def, 10N)."""
        return np.concatenate([self.prev_p, self.features()], axis=1)

    # ---------------------------------------------------------------- accelerations
    def defender_accel(self, action) -> np.ndarray:
        up, down, left, right, _stop = [float(x) for x in action]
        a = self.scene.def_a_max * np.array([right - left, up - down])
        return clip_norm(a, self.scene.def_a_max)

    def intruder_accel(self, j: int) -> np.ndarray:
        """Eq. 2 for intruder j (agent index), from the current state."""
        s = self.scene
        nei = [q for q in range(self.n)
               if q != j and self.running[q] and norm(self.pos[q] - self.pos[j]) <= s.d_nei]
        if not nei:
            f = s.k_rho * (self.c - self.pos[j]) + s.k_v * (np.zeros(2) - self.vel[j])
            return clip_norm(s.int_a_max * unit(f), s.int_a_max)
        total = np.zeros(2)
        for q in nei:
            rho = self.pos[q] - self.pos[j]
            vij = self.vel[q] - self.vel[j]
            n_ij, v_hat = unit(rho), unit(vij)
            cos = float(n_ij @ v_hat)  # zero when either vector is zero
            phi = -0.5 * ((1 - norm(rho) / s.d_nei) ** 2 + min(cos, 0.0) ** 2)
            total += phi * n_ij
        return clip_norm(s.evasion_gain * total / len(nei), s.int_a_max)

    # ---------------------------------------------------------------- one step
    def step(self, actions) -> tuple[np.ndarray, Events]:
        """actions: (n_def, 5). Returns the new observation and the step's events."""
        assert not self.ended
        s, nd = self.scene, self.nd
        self.k += 1
        k = self.k
        run0 = list(self.running)
        nearest0 = [self.nearest_running_intruder(i) for i in range(nd)]
        acc = [self.defender_accel(actions[i]) for i in range(nd)] + \
              [self.intruder_accel(j) for j in range(nd, self.n)]

        # Eq. 1 and the walls; done agents do not move.
        p0 = self.pos.copy()
        new_pos, new_vel = self.pos.copy(), self.vel.copy()
        for j in range(self.n):
            if not run0[j]:
                continue
            a = clip_norm(acc[j], self.a_max(j))
            v = clip_norm(self.vel[j] + a * s.dt, self.v_max(j))
            p = self.pos[j] + v * s.dt
            for ax in range(2):
                if p[ax] < 0.0:
                    p[ax], v[ax] = 0.0, 0.0
                elif p[ax] > s.arena:
                    p[ax], v[ax] = s.arena, 0.0
            new_pos[j], new_vel[j] = p, v

        # Swept collisions between agents running at the start of the step.
        int_damaged = [False] * self.m
        def_damaged = [False] * nd
        hitters: list[list[tuple[float, int]]] = [[] for _ in range(self.m)]
        for a_ in range(self.n):
            for b_ in range(a_ + 1, self.n):
                if not (run0[a_] and run0[b_]):
                    continue
                dmin = min_distance_during_step(p0[a_], new_pos[a_], p0[b_], new_pos[b_])
                if dmin > s.d_col:
                    continue
                if self.is_def(a_) and self.is_def(b_):  # defender-defender: both
                    def_damaged[a_] = def_damaged[b_] = True
                elif self.is_def(a_):  # defender a_ - intruder b_: only the intruder
                    int_damaged[b_ - nd] = True
                    hitters[b_ - nd].append((dmin, a_))
                else:  # intruder-intruder: both
                    int_damaged[a_ - nd] = int_damaged[b_ - nd] = True
        intercepted_by = [-1] * self.m
        for q in range(self.m):
            if hitters[q]:
                intercepted_by[q] = min(hitters[q])[1]  # the nearest hitting defender

        # Arrival, after damage.
        arrived_now = [run0[nd + q] and not int_damaged[q]
                       and norm(new_pos[nd + q] - self.c) <= s.region_radius
                       for q in range(self.m)]

        # Done agents leave the scene (running = 0, at rest).
        self.pos, self.vel = new_pos, new_vel
        for i in range(nd):
            if def_damaged[i]:
                self.running[i] = False
                self.vel[i] = 0.0
        for q in range(self.m):
            if int_damaged[q] or arrived_now[q]:
                self.running[nd + q] = False
                self.vel[nd + q] = 0.0
            if arrived_now[q]:
                self.arrived[q] = True
        for q in range(self.m):
            if intercepted_by[q] >= 0:
                self.n_icpt[intercepted_by[q]] += 1
                self.last_icpt_step[intercepted_by[q]] = k

        ended_now = (not any(self.running[nd:])) or k >= self.n_steps
        if ended_now:
            self.ended, self.end_step = True, k

        ev = Events(nearest=nearest0, intercepted_by=intercepted_by, int_damaged=int_damaged,
                    arrived=arrived_now, def_damaged=def_damaged, def_alive=run0[:nd],
                    ended=ended_now)
        self.events.append(ev)

        # Rewards of this step: r_usu at the new state, S_v (a)-(c) of this step.
        self.usual.append([self.r_usu(i) for i in range(nd)])
        self.sharp.append([self.step_sharp(i, ev, k) for i in range(nd)])
        self.mask.append(run0[:nd])

        obs = np.concatenate([self.prev_p, self.features()], axis=1)
        self.prev_p = self.features()
        return obs, ev

    # ---------------------------------------------------------------- rewards
    def r_usu(self, i: int) -> float:
        """Eq. 13 for defender i at the current state; distances over b_c."""
        s, r, bc = self.scene, self.reward, self.scene.arena
        total = 0.0
        q = self.nearest_running_intruder(i)
        if q >= 0:
            j = self.nd + q
            total += -r.k_alpha * norm(self.pos[i] - self.pos[j]) / bc
            total += r.k_alpha * norm(self.pos[j] - self.c) / bc
        d_sum = 0.0
        for q2 in range(self.m):
            j = self.nd + q2
            if self.running[j]:
                d_sum += norm(self.pos[j] - self.c) / bc
            elif self.arrived[q2]:
                d_sum += 0.0
            else:  # damaged
                d_sum += 1.0
        total += d_sum / self.m
        for j in range(self.nd):
            if j != i and self.running[j]:
                dist = norm(self.pos[j] - self.pos[i])
                if dist <= s.d_nei:
                    total -= (1 - dist / s.d_nei) ** 2
        return total

    def step_sharp(self, i: int, ev: Events, k: int) -> float:
        """S_v (a)-(c) of defender i in step k (T_e = k dt); 0 for a defender that was
        already done at the start of the step."""
        if not ev.def_alive[i]:
            return 0.0
        r = self.reward
        t_e = k * self.scene.dt
        total = 0.0
        for q in range(self.m):
            if ev.arrived[q]:
                if q == ev.nearest[i]:
                    total += r.sv_arrive_nearest * t_e
                else:
                    total += r.sv_arrive_other * t_e / self.m
        if ev.nearest[i] >= 0 and ev.intercepted_by[ev.nearest[i]] >= 0:
            total += r.sv_intercept * t_e
        if ev.def_damaged[i]:
            total += r.sv_damaged * t_e
        return total

    # ---------------------------------------------------------------- the episode's end
    def finish(self) -> Outcome:
        assert self.ended
        s, r, nd = self.scene, self.reward, self.nd
        K = self.end_step
        T = s.horizon
        t_c = K * s.dt
        arrived = sum(self.arrived)
        damaged = sum(1 for q in range(self.m) if not self.running[nd + q] and not self.arrived[q])
        surviving = sum(1 for i in range(nd) if self.running[i])
        success = surviving == nd and damaged == self.m

        # Fitness (Eq. 11).
        F_T = damaged * 1e4 + surviving * 1e3 + ((T - t_c) if success else t_c)
        F_m = []
        for i in range(nd):
            t_int = T if self.n_icpt[i] == 0 else self.last_icpt_step[i] * s.dt
            F_m.append(self.n_icpt[i] * 1e4 + (1e3 if self.running[i] else 0.0) + (T - t_int))

        # Events per defender: (n_e, S_v) pairs, the end event (d) included for the alive.
        mask = np.array(self.mask, dtype=bool)  # (K, nd)
        usual = np.array(self.usual) * mask
        sharp = np.array(self.sharp)  # already 0 where not alive at the start
        for i in range(nd):
            if self.running[i]:
                sharp[K - 1, i] += (r.sv_end if success else -r.sv_end) * t_c
        change = np.zeros_like(usual)
        for k in range(1, K):
            for i in range(nd):
                if mask[k, i]:
                    change[k, i] = usual[k, i] - usual[k - 1, i]
        revised = np.zeros_like(usual)
        dt = s.dt
        for i in range(nd):
            for n_e in range(1, K + 1):
                sv = sharp[n_e - 1, i]
                if sv == 0.0:
                    continue
                t_e = n_e * dt
                for kk in range(1, n_e + 1):
                    revised[kk - 1, i] += sv * 2 * dt * dt * kk / (t_e * (t_e + dt))
        revised *= mask
        terms = {"usual": usual, "change": change, "revised": revised, "sharp": sharp,
                 "mask": mask}
        R_T = {v: float(sum(terms[t] for t in parts).sum())
               for v, parts in VARIANT_TERMS.items()}
        return Outcome(success=success, damaged=damaged, arrived=arrived, surviving=surviving,
                       t_c=t_c, end_step=K, F_T=F_T, F_m=F_m, terms=terms, R_T=R_T)
