"""Intercept-time geometry and the defender action mapping, shared by the scripted
defenders and the actors' intercept inputs (``intercept_inputs``, read by ``features.py``).

Two layouts: most helpers take 2-vectors on a last axis of size 2 (``(..., 2)``); the
``c``-prefixed ones and ``intercept_time_cf`` take component-first vectors ``(2, ...)``,
the layout in which torch's CPU kernels vectorise (a strided ``v[..., 0]`` is about 5x
slower to compute with), used by ``assign``'s plan. Both do the same arithmetic in the
same order, so they give the same bits.
"""

from __future__ import annotations

import torch

from ..config import SceneConfig
from ..scene.geometry import clip_norm, cnorm

__all__ = ["BIG", "accel_to_action", "action_command", "cdot", "cunit", "dot", "fill",
           "intercept_inputs", "intercept_time", "intercept_time_cf", "lead_time", "select"]

BIG = 1e6  # a time (s) no episode reaches: "never" in slack and time computations


def accel_to_action(acc: torch.Tensor, a_max: float) -> torch.Tensor:
    """A desired acceleration (..., 2) -> 5 action values (up, down, left, right, stop).

    The scene maps actions back by a = a_max (right - left, up - down), so any
    acceleration of norm <= a_max is reproduced exactly; "stop" is always 0.
    """
    a = acc / a_max
    ax, ay = a[..., 0], a[..., 1]
    zero = torch.zeros_like(ax)
    out = torch.stack([ay.clamp(min=0), (-ay).clamp(min=0), (-ax).clamp(min=0),
                       ax.clamp(min=0), zero], dim=-1)
    return out.clamp(0.0, 1.0)


def action_command(actions: torch.Tensor) -> torch.Tensor:
    """5 action values (..., 5) -> the unclipped command (right - left, up - down) (..., 2)
    that the scene scales by a_max (and then clips to norm a_max); accel_to_action's inverse."""
    return torch.stack([actions[..., 3] - actions[..., 2], actions[..., 0] - actions[..., 1]], -1)


def dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a . b over a last axis of size 2."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def cdot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a . b of component-first vectors (2, ...) -> (...): a_x b_x + a_y b_y, both
    products in one op."""
    ab = a * b
    return ab[0] + ab[1]


def cunit(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """v / |v| of component-first vectors, the unit of a zero vector zero: the same values
    as ``scene.geometry.unit`` (which divides, where ``geometry.cunit`` multiplies), with
    the mask as a product (a zero may keep v's sign)."""
    n = cnorm(v)
    return v / n.clamp(min=eps) * (n > eps).to(v.dtype)


def select(cond: torch.Tensor, x: torch.Tensor | float, y: torch.Tensor | float) -> torch.Tensor:
    """``torch.where(cond, x, y)`` for finite floats, as x m + y (1 - m): the same values
    (a zero may change sign), and several times faster on the CPU, where ``torch.where``
    costs about ten multiplies."""
    m = cond.to(x.dtype if torch.is_tensor(x) else y.dtype)
    return x * m + y * (1 - m)


def lead_time(r: torch.Tensor, u: torch.Tensor, speed: float) -> torch.Tensor:
    """Smallest t >= 0 with |r + u t| = speed * t: a pursuer at constant ``speed``
    against a target at relative position r (..., 2) moving with constant velocity u.
    Where the target is as fast as the pursuer, the plain distance / speed."""
    a = speed * speed - dot(u, u)
    b = dot(r, u)
    c = dot(r, r)
    ok = a > 1e-9
    t = (b + torch.sqrt((b * b + a * c).clamp(min=0))) / torch.where(ok, a, torch.ones_like(a))
    return torch.where(ok, t, torch.sqrt(c) / speed).clamp(min=0)


def intercept_time_cf(r: torch.Tensor, u: torch.Tensor, w: torch.Tensor,
                      speed: torch.Tensor | float, a_max: float,
                      iters: int = 2) -> torch.Tensor:
    """``intercept_time`` on component-first vectors r, u, w (2, ...) -> tau (...)."""
    d = cunit(r)
    a = cdot(u, u) - speed * speed  # < 0 while the pursuer is the faster
    a4 = 4 * a
    a2 = 2 * a.clamp(max=-1e-6)
    ru, rr = cdot(r, u), cdot(r, r)
    tau = None
    for k in range(iters):  # the turning loss depends on the intercept direction
        e = d * speed - w
        loss = cdot(e, e) / (2 * a_max)
        b = 2 * (ru + speed * loss)
        c = rr - loss * loss
        disc = (b * b - a4 * c).clamp(min=0)
        tau = ((-b - torch.sqrt(disc)) / a2).clamp(min=0.0, max=BIG)
        tau = torch.maximum(tau, loss / speed)
        if k + 1 < iters:
            aim = r + u * tau
            n2 = cdot(aim, aim)
            # |aim|^2 > 1e-12 implies |aim| > 1e-12: unit(aim) is aim / |aim| there
            d = select(n2 > 1e-12, aim / torch.sqrt(n2).clamp(min=1e-12), d)
    return tau


def intercept_time(r: torch.Tensor, u: torch.Tensor, w: torch.Tensor,
                   speed: torch.Tensor | float, a_max: float, iters: int = 2) -> torch.Tensor:
    """Time tau (...) for a pursuer starting with velocity w (..., 2) and cruising at
    ``speed`` to meet a target at relative position r (..., 2) with constant velocity u:
    |r + u tau| = speed tau - |speed d - w|^2 / (2 a_max), the cruise less the distance lost
    turning to the intercept direction d (``iters`` fixed-point passes over d). At most BIG."""
    r, u, w = (x.movedim(-1, 0).contiguous() for x in torch.broadcast_tensors(r, u, w))
    return intercept_time_cf(r, u, w, speed, a_max, iters)


def fill(a: torch.Tensor, e: torch.Tensor, a_max: float) -> torch.Tensor:
    """a (..., 2) of norm <= a_max plus s * e (e a unit vector, s >= 0) of norm a_max: the
    spare actuator budget spent along e."""
    ae = dot(a, e)
    s = -ae + torch.sqrt((ae * ae - dot(a, a) + a_max * a_max).clamp(min=0))
    return clip_norm(a + s[..., None] * e, a_max)


def intercept_inputs(now: torch.Tensor, n_def: int, scene: SceneConfig,
                     center: torch.Tensor) -> torch.Tensor:
    """A defender observation's current half, batch-last (N, 5, R) blocks (SPEC §1; world
    frame, unscaled), with the region's centre (2,) divided by the arena size -> (n_int, n_def + 1, R):
    per intruder, each defender's predicted intercept time (this defender first, then the
    others by index; ``intercept_time_cf`` at v_max,def from the defender's velocity, with
    the turning loss) and the intruder's straight-line arrival time at the region at
    v_max,int, each min(t, T) in seconds; a done intruder or a done defender gives T."""
    m, nd = scene, n_def
    A, V = m.arena, m.def_v_max
    pos, vel = now[:, :2].transpose(0, 1), now[:, 2:4].transpose(0, 1)  # (2, N, R) views
    run = now[:, 4] > 0.5  # (N, R)
    own_v = vel[:, 0] * V  # (2, R)
    # each defender's position relative to this one and its velocity: (2, nd, R)
    s = torch.cat([torch.zeros_like(pos[:, :1]), pos[:, 1:nd]], 1) * A
    w = torch.cat([own_v[:, None], vel[:, 1:nd] * V + own_v[:, None]], 1)
    d_run = torch.cat([torch.ones_like(run[:1]), run[1:nd]])  # (nd, R)
    i = pos[:, nd:] * A  # (2, n_int, R), relative to this defender
    u = vel[:, nd:] * V + own_v[:, None]
    i_run = run[nd:]
    r = i[:, None] - s[:, :, None]  # (2, nd, n_int, R)
    tau = intercept_time_cf(r, u[:, None], w[:, :, None], V, m.def_a_max)  # (nd, n_int, R)
    tau = torch.where(d_run[:, None] & i_run[None], tau, torch.full_like(tau, m.horizon))
    c = (pos[:, 0] * A - center.to(now.dtype)[:, None] * A)[:, None] + i  # from the centre
    arrive = ((cnorm(c) - m.region_radius) / m.int_v_max).clamp(min=0)
    arrive = torch.where(i_run, arrive, torch.full_like(arrive, m.horizon))
    times = torch.cat([tau.transpose(0, 1), arrive[:, None]], 1)  # (n_int, nd + 1, R)
    return times.clamp(max=m.horizon)
