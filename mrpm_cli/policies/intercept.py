"""Intercept-time geometry and the defender action mapping, shared by the scripted
defenders and the actors' intercept inputs (``features.py``).

Two layouts: most helpers take 2-vectors on a last axis of size 2 (``(..., 2)``); the
``c``-prefixed ones and ``intercept_time_cf`` take component-first vectors ``(2, ...)``,
the layout in which torch's CPU kernels vectorise (a strided ``v[..., 0]`` is about 5x
slower to compute with), used by ``assign``'s plan. Both do the same arithmetic in the
same order, so they give the same bits.
"""

from __future__ import annotations

import torch

from ..scene.geometry import clip_norm, cnorm

__all__ = ["BIG", "accel_to_action", "action_command", "cdot", "cunit", "dot", "fill",
           "intercept_time", "intercept_time_cf", "lead_time"]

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
    """a . b of component-first vectors (2, ...) -> (...)."""
    return a[0] * b[0] + a[1] * b[1]


def cunit(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """v / |v| of component-first vectors, the unit of a zero vector zero; the same bits
    as ``scene.geometry.unit`` (which divides, where ``geometry.cunit`` multiplies)."""
    n = cnorm(v)
    return torch.where(n > eps, v / n.clamp(min=eps), torch.zeros_like(v))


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
    tau = None
    for _ in range(iters):  # the turning loss depends on the intercept direction
        sd = d * speed
        loss = cdot(sd - w, sd - w) / (2 * a_max)
        a = cdot(u, u) - speed * speed  # < 0 while the pursuer is the faster
        b = 2 * (cdot(r, u) + speed * loss)
        c = cdot(r, r) - loss * loss
        disc = (b * b - 4 * a * c).clamp(min=0)
        a = torch.where(a < -1e-6, a, torch.full_like(a, -1e-6))
        tau = ((-b - torch.sqrt(disc)) / (2 * a)).clamp(min=0, max=BIG)
        tau = torch.maximum(tau, loss / speed)
        aim = r + u * tau
        d = torch.where(cdot(aim, aim) > 1e-12, cunit(aim), d)
    return tau


def intercept_time(r: torch.Tensor, u: torch.Tensor, w: torch.Tensor,
                   speed: torch.Tensor | float, a_max: float, iters: int = 2) -> torch.Tensor:
    """Time tau (...) for a pursuer starting with velocity w (..., 2) and cruising at
    ``speed`` to meet a target at relative position r (..., 2) with constant velocity u:
    |r + u tau| = speed tau - |speed d - w|^2 / (2 a_max), the cruise less the distance lost
    turning to the intercept direction d (``iters`` fixed-point passes over d). At most BIG."""
    r, u, w = torch.broadcast_tensors(r, u, w)
    return intercept_time_cf(r.movedim(-1, 0), u.movedim(-1, 0), w.movedim(-1, 0), speed,
                           a_max, iters)


def fill(a: torch.Tensor, e: torch.Tensor, a_max: float) -> torch.Tensor:
    """a (..., 2) of norm <= a_max plus s * e (e a unit vector, s >= 0) of norm a_max: the
    spare actuator budget spent along e."""
    ae = dot(a, e)
    s = -ae + torch.sqrt((ae * ae - dot(a, a) + a_max * a_max).clamp(min=0))
    return clip_norm(a + s[..., None] * e, a_max)
