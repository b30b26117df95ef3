"""Why the scene runs on torch: its two heaviest kernels in numpy and in torch.

    python benchmarks/backend.py [--threads 1] [--batch 4096]

Times the swept pairwise collision check and the intruder rule (Eq. 2) for 3v5 with the
batch as the innermost axis, in float32, on one thread by default. Run on a quiet machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from mrpm_cli.config import SceneConfig
from mrpm_cli.scene.geometry import cswept_min_distance
from mrpm_cli.scene.intruders import proposed_accel


def np_swept(p0, p1):
    r0 = p0[:, None, :, :] - p0[:, :, None, :]
    dr = (p1[:, None, :, :] - p1[:, :, None, :]) - r0
    dd = dr[0] * dr[0] + dr[1] * dr[1]
    s = np.clip(-(r0[0] * dr[0] + r0[1] * dr[1]) / np.maximum(dd, 1e-30), 0.0, 1.0)
    q = r0 + s * dr
    return np.sqrt(q[0] * q[0] + q[1] * q[1])


def np_intruders(pos, vel, run, cfg, center, not_self):
    nd = cfg.n_def
    p_i, v_i = pos[:, nd:], vel[:, nd:]
    rho = pos[:, None] - p_i[:, :, None]
    v_ij = vel[:, None] - v_i[:, :, None]
    dist = np.sqrt(rho[0] ** 2 + rho[1] ** 2)
    nei = (dist <= cfg.d_nei).astype(pos.dtype) * run[None] * not_self
    vn = np.sqrt(v_ij[0] ** 2 + v_ij[1] ** 2)
    cos = (rho[0] * v_ij[0] + rho[1] * v_ij[1]) / np.maximum(dist * vn, 1e-12)
    phi = -0.5 * ((1 - dist / cfg.d_nei) ** 2 + np.minimum(cos, 0.0) ** 2)
    count = nei.sum(1)
    w = nei * phi / np.maximum(dist, 1e-12)
    evade = (w * rho).sum(2) * (cfg.evasion_gain / np.maximum(count, 1))
    a = cfg.k_rho * (center - p_i) - cfg.k_v * v_i
    a = a / np.maximum(np.sqrt(a[0] ** 2 + a[1] ** 2), 1e-12) * cfg.int_a_max
    has = (count > 0).astype(pos.dtype)
    acc = has * evade + (1 - has) * a
    n = np.sqrt(acc[0] ** 2 + acc[1] ** 2)
    return acc * np.minimum(cfg.int_a_max / np.maximum(n, 1e-12), 1.0)


def best_of(fn, repeats=30):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=4096)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = SceneConfig(n_def=3, n_int=5)
    n, m, b = cfg.n_agents, cfg.n_int, args.batch
    rs = np.random.default_rng(0)
    pos = (rs.random((2, n, b)) * 200).astype(np.float32)
    pos1 = pos + rs.normal(size=pos.shape).astype(np.float32)
    vel = rs.normal(size=(2, n, b)).astype(np.float32)
    run = np.ones((n, b), np.float32)
    center = np.full((2, 1, 1), 100.0, np.float32)
    not_self = np.ones((m, n, 1), np.float32)
    not_self[np.arange(m), cfg.n_def + np.arange(m)] = 0
    t = {k: torch.from_numpy(v) for k, v in dict(pos=pos, pos1=pos1, vel=vel, run=run,
                                                  center=center, not_self=not_self).items()}
    rows = [
        ("swept collisions (N x N pairs)", best_of(lambda: np_swept(pos, pos1)),
         best_of(lambda: cswept_min_distance(t["pos"], t["pos1"]))),
        ("intruder rule, Eq. 2 (M x N pairs)",
         best_of(lambda: np_intruders(pos, vel, run, cfg, center, not_self)),
         best_of(lambda: proposed_accel(t["pos"], t["vel"], t["run"], cfg, t["center"],
                                        t["not_self"]))),
    ]
    print(f"3v5, B = {b}, float32, batch-last, {args.threads} thread(s); best of 30, ms")
    print(f"{'kernel':36s} {'numpy':>8s} {'torch':>8s}")
    for name, a, c in rows:
        print(f"{name:36s} {a:8.3f} {c:8.3f}")


if __name__ == "__main__":
    main()
