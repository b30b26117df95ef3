"""Play batches of whole episodes with any defender policy and summarise them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch

from ..config import RewardConfig, SceneConfig
from ..fitness import member_fitness, team_fitness
from ..rewards import (RewardTerms, end_sharp_values, episode_terms, step_sharp_values,
                       team_reward, usual_reward)
from .mrpe import MRPE, SceneState, select_episodes


class Policy(Protocol):
    """Anything that maps the scene to defender actions (B, n_def, 5) in [0, 1]."""

    def __call__(self, state: SceneState, obs: torch.Tensor) -> torch.Tensor: ...


@dataclass(frozen=True)
class EpisodeResults:
    """Per-episode outcomes of a batch, every tensor (B, ...) on the scene's device."""

    seeds: torch.Tensor  # (B,)
    success: torch.Tensor  # (B,) bool, Definition 1
    damaged_intruders: torch.Tensor  # (B,)
    arrived_intruders: torch.Tensor  # (B,)
    surviving_defenders: torch.Tensor  # (B,)
    completion_time: torch.Tensor  # (B,) T_c, seconds
    team_fitness: torch.Tensor  # (B,) F_T
    member_fitness: torch.Tensor  # (B, n_def) F_m
    team_reward_full: torch.Tensor  # (B,) R_T under the full reward
    team_reward: torch.Tensor  # (B,) R_T under the configured variant
    terms: RewardTerms | None  # every reward term per step (kept with a record)
    final_state: SceneState
    record: "EpisodeRecord | None" = None  # every step, when asked for


@dataclass(frozen=True)
class EpisodeRecord:
    """Everything a learner or a figure needs from every step, stacked over the K steps
    played; step k (1..K) takes obs[:, k-1] to obs[:, k]."""

    obs: torch.Tensor  # (B, K+1, n_def, 10N)
    actions: torch.Tensor  # (B, K, n_def, 5)
    terminal: torch.Tensor  # (B, K, n_def) bool: no bootstrap after this step (damaged
    #                         defender, or every intruder done); a time limit is not terminal
    pos: torch.Tensor  # (B, K+1, N, 2)
    running: torch.Tensor  # (B, K+1, N) bool


@torch.inference_mode()  # no autograd bookkeeping: 15-25 % less time per small op
def play(env: MRPE, policy: Policy, seeds: torch.Tensor | None, reward: RewardConfig,
         keep_terms: bool = False, record: bool = False, compact: bool = False,
         start: tuple[SceneState, torch.Tensor] | None = None) -> EpisodeResults:
    """Play one batch of episodes to the end (all done, or T) and summarise them.
    ``keep_terms`` keeps every reward term per step; ``record`` every step's observations,
    actions and positions (``EpisodeResults.record``). ``compact`` drops finished episodes
    from the batch as it goes (same results, fewer steps computed); it needs a policy that
    takes any batch size and cannot be combined with ``record``. ``start``: a (state,
    observation) to continue from instead of the episodes of ``seeds`` from their start
    (the rewards of the steps before it are then 0). Runs in inference mode: the results
    are inference tensors (read them, clone them to change them in place)."""
    cfg: SceneConfig = env.cfg
    nd = env.n_def
    state, obs = env.reset(seeds) if start is None else start
    b, steps = state.seeds.shape[0], cfg.n_steps
    # Per-step reward inputs of every episode; rows of finished episodes stay 0 / masked.
    usual = torch.zeros(b, steps, nd, dtype=env.dtype, device=env.device)
    sharp = torch.zeros_like(usual)
    mask = torch.zeros(b, steps, nd, dtype=torch.bool, device=env.device)
    rows = slice(None)  # which episodes are still in the batch (indices once compacted)
    finished: list[tuple[torch.Tensor, SceneState]] = []
    obs_l, act_l, term_l, pos_l, run_l = [obs], [], [], [state.pos], [state.running]
    while state.step < steps and not bool(state.ended.all()):
        actions = policy(state, obs)
        state, obs, ev = env.step(state, actions)
        k = state.step - 1
        usual[rows, k] = usual_reward(state.pos, state.running, state.arrived, cfg, reward,
                                      env.center)
        sharp[rows, k] = step_sharp_values(ev.nearest, ev.intercepted_by, ev.arrived,
                                           ev.def_damaged, state.step, cfg, reward, env.dtype)
        mask[rows, k] = ev.def_alive
        if record:
            intruders_done = ev.ended & ~state.running[:, nd:].any(-1)  # (B,)
            obs_l.append(obs)
            act_l.append(actions)
            term_l.append(ev.def_damaged | intruders_done[:, None])
            pos_l.append(state.pos)
            run_l.append(state.running)
        elif compact and 8 * int(state.ended.sum()) >= len(obs) and state.step < steps:
            done = state.ended.nonzero()[:, 0]
            if len(done) < len(obs):
                going = (~state.ended).nonzero()[:, 0]
                if isinstance(rows, slice):
                    rows = torch.arange(b, device=env.device)
                finished.append((rows[done], select_episodes(state, done)))
                rows, state, obs = rows[going], select_episodes(state, going), obs[going]
    if finished:
        finished.append((rows, state))
        order = torch.cat([r for r, _ in finished]).argsort()
        parts = [s for _, s in finished]
        state = select_episodes(SceneState(**{
            f: torch.cat([getattr(p, f) for p in parts]) for f in state.__dict__ if f != "step"},
            step=state.step), order)
    played = state.step
    rec = None
    if record:
        rec = EpisodeRecord(obs=torch.stack(obs_l, 1), actions=torch.stack(act_l, 1),
                            terminal=torch.stack(term_l, 1), pos=torch.stack(pos_l, 1),
                            running=torch.stack(run_l, 1))
    return summarise(env, state, usual[:, :played].contiguous(), sharp[:, :played].contiguous(),
                     mask[:, :played].contiguous(), reward, keep_terms, rec)


def summarise(env: MRPE, state: SceneState, usual: torch.Tensor, sharp: torch.Tensor,
              mask: torch.Tensor, reward: RewardConfig, keep_terms: bool,
              record: EpisodeRecord | None = None) -> EpisodeResults:
    """Outcomes of finished episodes from the final state and the per-step records
    (B, K, n_def), K the steps played."""
    cfg, nd, dtype = env.cfg, env.n_def, env.dtype
    int_running = state.running[:, nd:]
    arrived = state.arrived.sum(-1)
    damaged = (~int_running & ~state.arrived).sum(-1)
    def_running = state.running[:, :nd]
    surviving = def_running.sum(-1)
    success = def_running.all(-1) & (damaged == cfg.n_int)
    t_c = state.end_step.to(dtype) * cfg.dt
    end_idx = (state.end_step - 1).clamp(max=sharp.shape[1] - 1)
    end_value = end_sharp_values(success, def_running, t_c, reward)  # (B, nd)
    sharp = sharp.clone()
    sharp.scatter_add_(1, end_idx[:, None, None].expand(-1, 1, nd), end_value[:, None])
    terms = episode_terms(usual, sharp, mask)
    f_t = team_fitness(success, damaged.to(dtype), surviving.to(dtype), t_c, cfg.horizon)
    f_m = member_fitness(state.n_intercepts.to(dtype), def_running.to(dtype),
                         state.last_intercept.to(dtype) * cfg.dt, cfg.horizon)
    return EpisodeResults(
        seeds=state.seeds, success=success, damaged_intruders=damaged, arrived_intruders=arrived,
        surviving_defenders=surviving, completion_time=t_c, team_fitness=f_t,
        member_fitness=f_m, team_reward_full=team_reward(terms, "full"),
        team_reward=team_reward(terms, reward.variant),
        terms=terms if keep_terms or record is not None else None, final_state=state,
        record=record)
