"""n-step transitions from whole recorded episodes (``maddpg.n_step``; not in the paper).

With n = 1 this is the paper's one-step transition. With n > 1, the transition from step s
of an episode carries, for each defender i,

    R_i = sum_{j<m} gamma^j r_i[s+j]   (stopping after defender i's terminal step)
    next_obs = obs[s+m],   done_i = 1 if defender i terminated within the m steps,

with m = min(n, L - s) the same for the whole row (L: the episode's live steps), so the
TD target is R_i + gamma^m (1 - done_i) Q'_i(obs[s+m], mu'(obs[s+m])). A window cut by
the time limit keeps m < n and still bootstraps (the time limit is not terminal). The
actions at s+1..s+m-1 are the ones played (uncorrected off-policy, as in D4PG).
"""

from __future__ import annotations

import torch

Tensor = torch.Tensor


def n_step_transitions(obs: Tensor, rewards: Tensor, terminal: Tensor, live: Tensor,
                       n: int, gamma: float) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Episodes of K steps (B episodes; obs (B, K+1, n_def, D), rewards and terminal
    (B, K, n_def), live (B, K): steps with a running defender, a prefix of each episode)
    -> (rewards, next_obs, done, horizon) of the transition from every step: (B, K,
    n_def), (B, K, n_def, D), (B, K, n_def) float, (B, K) float."""
    if n < 1:
        raise ValueError("n must be at least 1")
    b, k = rewards.shape[:2]
    total = torch.zeros_like(rewards)
    done = torch.zeros_like(terminal)
    alive = torch.ones_like(terminal)  # defender i's reward still counts at this offset
    horizon = torch.zeros(b, k, dtype=torch.long, device=rewards.device)
    for j in range(n):  # a short loop over offsets; every episode, step and agent at once
        r, term, on = _ahead(rewards, j), _ahead(terminal, j), _ahead(live, j)
        use = alive & on[..., None]
        total = total + (gamma ** j) * torch.where(use, r, torch.zeros_like(r))
        done = done | (use & term)
        alive = alive & ~term
        horizon = horizon + on.long()
    return total, at_horizon(obs, horizon), done.float(), horizon.to(rewards.dtype)


def at_horizon(x: Tensor, horizon: Tensor) -> Tensor:
    """Per-step values of whole episodes (B, K+1, ...) taken m = ``horizon`` (B, K) steps
    ahead of every step s: x[:, s+m] (B, K, ...), e.g. a transition's next_obs."""
    b, k = horizon.shape
    steps = torch.arange(k, device=x.device)[None, :] + horizon.long()  # index of x[s+m]
    idx = steps.reshape(b, k, *([1] * (x.dim() - 2))).expand(b, k, *x.shape[2:])
    return torch.gather(x, 1, idx)


def _ahead(x: Tensor, j: int) -> Tensor:
    """x[:, s+j] at position s, padded with zeros (False) past the last step."""
    if j == 0:
        return x
    pad = torch.zeros_like(x[:, :j])
    return torch.cat([x[:, j:], pad], 1)


def gae(rewards: Tensor, values: Tensor, terminal: Tensor, live: Tensor, gamma: float,
        lam: float) -> tuple[Tensor, Tensor]:
    """Generalised advantage estimates (Schulman et al. 2016) of whole recorded episodes:
    rewards, terminal, live (B, K, n_def) (live: defender i acted at step k), values
    (B, K+1, n_def), values[:, k] = V(obs[:, k]) -> (advantages, returns) (B, K, n_def),
    zero where not live.

        delta_k = r_k + gamma (1 - terminal_k) V_{k+1} - V_k
        A_k     = delta_k + gamma lam (1 - terminal_k) live_{k+1} A_{k+1},   A_K = 0

    so a terminal step (damaged, or every intruder done) does not bootstrap, and the last
    step at the time limit bootstraps from V(obs_K) (the time limit is not terminal, as for
    MADDPG). Returns are A + V, the critics' targets."""
    go = (~terminal).to(values.dtype)
    on = live.to(values.dtype)
    delta = (rewards + gamma * go * values[:, 1:] - values[:, :-1]) * on
    carry = go * torch.cat([on[:, 1:], torch.zeros_like(on[:, :1])], 1) * (gamma * lam)
    adv = torch.zeros_like(delta)
    running = torch.zeros_like(delta[:, 0])
    for k in range(delta.shape[1] - 1, -1, -1):  # over time steps: every episode and agent at once
        running = delta[:, k] + carry[:, k] * running
        adv[:, k] = running
    return adv, (adv + values[:, :-1]) * on
