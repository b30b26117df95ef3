"""Where do defenders fail? Interceptions per defender, timing, and the last intruder
(``mrpm diagnose failures``).

``failure_table`` plays one policy on a batch of episodes, every step recorded, and
measures:

- SR, damaged and arrived intruders;
- how the interceptions split over the defenders (each episode's counts, highest first,
  e.g. "2+1": one defender intercepted two intruders, the other one);
- the median time at which the 1st, 2nd, ... intruder was done (damaged or arrived);
- the pursuit cosine: the mean cosine between each running defender's acceleration
  command and the direction to its nearest running intruder, over every step and over the
  2 s after the intruder it was nearest to was done while others still run (a defender
  that re-targets at once stays near 1);
- over the episodes in which exactly one intruder arrived: at the moment the other
  intruders were all done, that intruder's distance from the region's centre, the
  nearest and farthest defender's distance to it, the time it had left, and the nearest
  and farthest defender's distance to it just before it arrived.
"""

from __future__ import annotations

import numpy as np
import torch

from .policies.intercept import action_command
from .scene import MRPE
from .scene.rollout import play


def failure_table(env: MRPE, policy, seeds: torch.Tensor, reward) -> dict:
    """The measures of the module doc for one policy on ``seeds`` (a JSON-ready dict)."""
    nd, dt = env.n_def, env.cfg.dt
    with torch.inference_mode():
        res = play(env, policy, seeds, reward, record=True)
    running = res.record.running.cpu().numpy()[:, :, nd:]  # (B, K+1, M)
    pos = res.record.pos.cpu().numpy()
    center = np.asarray(env.cfg.center)
    still = running[:, -1]
    done_at = np.where(still, running.shape[1], np.argmax(~running, axis=1))  # first step done
    kills = res.final_state.n_intercepts.cpu().numpy()
    split = ["+".join(str(k) for k in sorted(row, reverse=True)) for row in kills]
    names, counts = np.unique(split, return_counts=True)
    arrived = res.arrived_intruders.cpu().numpy()
    out = {"success": float(res.success.float().mean()),
           "damaged": float(res.damaged_intruders.float().mean()),
           "arrived": float(arrived.mean()),
           "split": {n: int(c) for n, c in sorted(zip(names, counts), key=lambda x: -x[1])},
           "done_times": (np.median(np.sort(done_at, 1), 0) * dt).round(1).tolist()}
    arrivals = res.final_state.arrived.cpu().numpy()
    last = []
    for b in np.where((arrived == 1) & ~still.any(1))[0]:
        j = int(np.argmax(arrivals[b]))
        others = np.delete(done_at[b], j)
        k = int(others.max()) if others.size else 0  # the others are all done by step k
        ka = int(done_at[b, j])
        if k >= ka:
            continue  # it arrived before the others were done
        d_now = np.linalg.norm(pos[b, k, :nd] - pos[b, k, nd + j], axis=1)
        d_end = np.linalg.norm(pos[b, ka - 1, :nd] - pos[b, ka - 1, nd + j], axis=1)
        last.append([np.linalg.norm(pos[b, k, nd + j] - center), d_now.min(), d_now.max(),
                     (ka - k) * dt, d_end.min(), d_end.max()])
    out.update(_retargeting(res.record, nd, int(round(2.0 / dt))))
    out["last_intruder"] = (np.median(np.asarray(last), 0).round(1).tolist() if last else None)
    out["last_intruder_episodes"] = len(last)
    return out


def _retargeting(rec, nd: int, window: int) -> dict:
    """Mean cosine between each running defender's acceleration command and the direction
    to its nearest running intruder: over every step, and over the ``window`` steps after
    the intruder it was nearest to was done (damaged or arrived) while others still run."""
    pos, running = rec.pos[:, :-1], rec.running[:, :-1]  # the state each action was taken in
    cmd = action_command(rec.actions)  # (B, K, nd, 2)
    rel = pos[:, :, None, nd:] - pos[:, :, :nd, None]  # (B, K, nd, M, 2)
    dist = torch.where(running[:, :, None, nd:], rel.norm(dim=-1), torch.inf)
    near = dist.argmin(-1)  # (B, K, nd)
    any_int = running[:, :, nd:].any(-1, keepdim=True)
    to = torch.gather(rel, 3, near[..., None, None].expand(*near.shape, 1, 2)).squeeze(3)
    cos = (cmd * to).sum(-1) / (cmd.norm(dim=-1) * to.norm(dim=-1)).clamp_min(1e-9)
    valid = running[:, :, :nd] & any_int & (cmd.norm(dim=-1) > 1e-6)
    # the intruder nearest at step k-1 is no longer running at step k
    was = torch.gather(running[:, 1:, None, nd:].expand(-1, -1, nd, -1), 3,
                       near[:, :-1, :, None]).squeeze(-1)
    lost = torch.zeros_like(valid)
    lost[:, 1:] = ~was & any_int[:, 1:]
    after = torch.zeros_like(valid)
    for j in range(window):  # mark the window after each loss
        after[:, j:] |= lost[:, : lost.shape[1] - j]
    sel = valid & after
    return {"cos_all": float(cos[valid].mean()),
            "cos_after_loss": float(cos[sel].mean()) if sel.any() else float("nan")}
