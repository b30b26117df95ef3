"""A PettingZoo ``ParallelEnv`` over one MRPE episode (B = 1), for outside RL libraries.

    from mrpm_cli.pettingzoo import parallel_env
    env = parallel_env(case="2v3", seed=0, reward="full")
    obs, infos = env.reset()
    while env.agents:
        obs, rew, term, trunc, infos = env.step({a: env.action_space(a).sample()
                                                 for a in env.agents})

Agents are the defenders ``"defender_0"``, ...; the intruders follow their rule inside the
scene (SPEC §1). Observation: Box(-inf, inf, (10N,), float32), the scene's o_i (SPEC §1;
every component is O(1): positions over b_c, velocities over v_max of the defenders, Run
flags). Action: Box(0, 1, (5,), float32), (up, down, left, right, stop); values outside
[0, 1] are clipped. Only ``render_mode=None`` exists (no rendering).

Episodes. ``reset(seed=s)`` reseeds: it plays episode 0 of seed s, and the resets after it
(``seed=None``) play episodes 1, 2, ... of s. Episode e of seed s is the project's
training episode ``rng.train_seeds(s, e, 1)``, so it is the same episode as in a batched
rollout. The constructor's ``seed`` seeds the first reset without a seed (none: a random
one). Seeds are taken modulo 2^30.

Ending. A damaged defender is terminated and leaves ``env.agents`` after the step it was
damaged in. When every intruder is done the episode terminates for every defender left;
at T (300 steps) the ones left are truncated. When every defender is damaged the episode
is over for PettingZoo (``env.agents`` is empty; the infos say
``success`` False: it cannot be one).

Rewards (SPEC §2). r_rev (Eq. 15) spreads an event's sharp value S_v over every step
*before* it, so it is only known in hindsight. The per-step reward of each variant is:

- ``u``: r_usu + S_v of the step's events (+ the end event (d) at the last step). Exact.
- ``uc``: r_usu + r_cha. Exact.
- ``full``: r_usu + r_cha, i.e. the variant without r_rev (the part known at the step).
- ``ur``: r_usu, likewise without r_rev.

For every variant, ``infos[agent]["hindsight_rewards"]`` (float32 array, one value per
step the agent played) holds the variant's exact per-step rewards, r_rev included, in the
info of the step at which the agent leaves (its damage, the episode's end or T). They are
final then: a defender's later events, the end event included, never apply to it after it
is damaged. For ``u``/``uc`` they equal the rewards delivered step by step; for
``full``/``ur`` use them to relabel the episode's transitions (the project's trainers do
this: transitions enter the replay buffer only once the episode's rewards are final).

Infos, every step: ``step``, ``intercepted`` (interceptions by all defenders so far),
``intruders_damaged``, ``intruders_arrived``, ``intruders_running``, and for the agent
``my_intercepts``, ``intercepted_now`` (its interceptions this step) and ``damaged`` (this
step). At the episode's end also ``success`` (Definition 1), ``completion_time`` (T_c, s)
and ``team_reward_full`` (R_T, Eq. 16).
"""

from __future__ import annotations

import numpy as np
import torch

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError("mrpm_cli.pettingzoo needs pettingzoo (and gymnasium): "
                      "pip install 'mrpm[pettingzoo]'") from exc

from . import rng
from .config import build_config
from .rewards import (VARIANTS, RewardTerms, episode_terms, step_sharp_values, usual_reward,
                      variant_reward)
from .scene.mrpe import MRPE, SceneState
from .scene.rollout import summarise

_SEED_SPACE = 1 << 30

__all__ = ["MRPEParallelEnv", "parallel_env"]


def parallel_env(case: str | None = "2v3", preset: str | None = None, seed: int | None = None,
                 reward: str | None = None) -> "MRPEParallelEnv":
    """The MRPE scene of ``preset`` (default ``2v3``) with ``case`` defenders and intruders
    ("NvM"; ``None`` keeps the preset's), training on ``reward`` (full | u | ur | uc;
    ``None``: the preset's variant)."""
    overrides = () if reward is None else (f"reward.variant={reward}",)
    return MRPEParallelEnv(build_config(preset, case, overrides), seed=seed)


class MRPEParallelEnv(ParallelEnv):
    """One MRPE episode at a time; see the module's docstring."""

    metadata = {"name": "mrpm_mrpe_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, cfg, seed: int | None = None, render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError("MRPEParallelEnv has no rendering: render_mode must be None")
        self.render_mode = None
        self.cfg = cfg
        self.scene = MRPE(cfg.scene, "cpu", torch.float32)
        self.variant = cfg.reward.variant
        self.possible_agents = [f"defender_{i}" for i in range(cfg.scene.n_def)]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(-np.inf, np.inf, (cfg.scene.obs_dim,), np.float32)
        self._act_space = spaces.Box(0.0, 1.0, (5,), np.float32)
        self._base = (int(np.random.SeedSequence().entropy) if seed is None else seed) \
            % _SEED_SPACE
        self._episode = 0
        self.scene_state: SceneState | None = None  # the scene, read-only, for inspection

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space  # one object for every agent, as PettingZoo asks

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def render(self) -> None:
        return None

    def close(self) -> None:
        """Nothing to release: the scene holds no files, windows or processes."""

    # ------------------------------------------------------------------ episodes
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._base, self._episode = int(seed) % _SEED_SPACE, 0
        seeds = rng.train_seeds(self._base, self._episode, 1)
        self._episode += 1
        with torch.no_grad():
            self.scene_state, obs = self.scene.reset(seeds)
        self.agents = self.possible_agents[:]
        self._usual: list[torch.Tensor] = []  # per step, (1, n_def) each
        self._sharp: list[torch.Tensor] = []
        self._mask: list[torch.Tensor] = []
        infos = {a: {"step": 0, "episode_seed": int(seeds[0])} for a in self.agents}
        return self._obs_dict(obs, self.agents), infos

    def step(self, actions: dict):
        if not self.agents:
            return {}, {}, {}, {}, {}
        live = self.agents
        missing = [a for a in live if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {', '.join(missing)}")
        act = np.zeros((1, self.scene.n_def, 5), np.float32)  # done defenders: ignored anyway
        for a in live:
            act[0, self.possible_agents.index(a)] = np.clip(
                np.asarray(actions[a], np.float32).reshape(5), 0.0, 1.0)
        scene, rcfg = self.cfg.scene, self.cfg.reward
        with torch.no_grad():
            state, obs, ev = self.scene.step(self.scene_state, torch.from_numpy(act))
            self.scene_state = state
            usual = usual_reward(state.pos, state.running, state.arrived, scene, rcfg,
                                 self.scene.center)
            sharp = step_sharp_values(ev.nearest, ev.intercepted_by, ev.arrived,
                                      ev.def_damaged, state.step, scene, rcfg)
            self._usual.append(usual)
            self._sharp.append(sharp)
            self._mask.append(ev.def_alive)
            over = bool(state.ended[0])
            leaving = over or bool(ev.def_damaged.any())
            terms, results = self._terms(over) if leaving else (self._last_terms(), None)
            per_step = self._per_step(terms, -1)  # (n_def,), the parts known at the step

        nd = self.scene.n_def
        run = state.running[0]
        int_run, arrived = run[nd:], state.arrived[0]
        common = {"step": state.step, "intercepted": int(state.n_intercepts.sum()),
                  "intruders_damaged": int((~int_run & ~arrived).sum()),
                  "intruders_arrived": int(arrived.sum()),
                  "intruders_running": int(int_run.sum())}
        if over:
            common.update(success=bool(results.success[0]),
                          completion_time=float(results.completion_time[0]),
                          team_reward_full=float(results.team_reward_full[0]))
        elif not bool(run[:nd].any()):  # every defender damaged: over for PettingZoo
            common["success"] = False
        truncate = over and bool(int_run.any())  # ended at T with intruders still running
        hindsight = variant_reward(terms, self.variant)[0] if leaving else None  # (K, n_def)

        rewards, terms_d, truncs, infos = {}, {}, {}, {}
        for a in live:
            i = self.possible_agents.index(a)
            damaged = bool(ev.def_damaged[0, i])
            rewards[a] = float(per_step[i])
            terms_d[a] = damaged or (over and not truncate)
            truncs[a] = not damaged and truncate
            infos[a] = dict(common, my_intercepts=int(state.n_intercepts[0, i]),
                            intercepted_now=int((ev.intercepted_by[0] == i).sum()),
                            damaged=damaged)
            if terms_d[a] or truncs[a]:
                infos[a]["hindsight_rewards"] = hindsight[:, i].numpy().astype(np.float32)
        observations = self._obs_dict(obs, live)
        self.agents = [a for a in live if not (terms_d[a] or truncs[a])]
        return observations, rewards, terms_d, truncs, infos

    # ------------------------------------------------------------------ helpers
    def _terms(self, over: bool):
        """Every reward term of the episode so far, (1, K, n_def); at the end with (d), as
        the project's rollouts compute them (``rollout.summarise``)."""
        usual, sharp, mask = (torch.stack(x, 1) for x in (self._usual, self._sharp,
                                                           self._mask))
        if over:
            results = summarise(self.scene, self.scene_state, usual, sharp, mask,
                                self.cfg.reward, keep_terms=True)
            return results.terms, results
        return episode_terms(usual, sharp, mask), None

    def _last_terms(self) -> RewardTerms:
        """The terms of the last step alone, (1, 1, n_def), as ``episode_terms`` gives them
        (r_rev left at 0: it is never delivered per step)."""
        mask = self._mask[-1]
        usual = self._usual[-1] * mask
        change = (usual - self._usual[-2]) * mask if len(self._usual) > 1 \
            else torch.zeros_like(usual)
        one = lambda x: x[:, None]  # noqa: E731
        return RewardTerms(usual=one(usual), change=one(change),
                           revised=one(torch.zeros_like(usual)),
                           sharp=one(self._sharp[-1] * mask), mask=one(mask))

    def _per_step(self, terms: RewardTerms, k: int) -> torch.Tensor:
        """The variant's reward at step index k without r_rev (which needs hindsight)."""
        parts = [p for p in VARIANTS[self.variant] if p != "revised"]
        return sum(getattr(terms, p)[0, k] for p in parts)

    def _obs_dict(self, obs: torch.Tensor, agents: list[str]) -> dict:
        o = obs[0].contiguous().numpy()
        return {a: o[self.possible_agents.index(a)].copy() for a in agents}
