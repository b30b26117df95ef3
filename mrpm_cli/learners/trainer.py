"""One generation of MRPM, MRPM-we, MADDPG or DE (SPEC §4, the paper's Fig. 2).

A generation, for the population methods:

1. Every parent team and every DE trial team plays K episodes, parent i and trial i on the
   same fresh episode seeds, all in one scene batch with x_PG's exploration episodes
   (noise-free for the population, noisy for x_PG). Fitness is the mean F_T / F_m over
   those episodes, so every DE comparison is between fitness from fresh, shared episodes
   (the noisy-fitness rule of SPEC §4). Every transition goes to the replay buffer.
2. DE selection (Eq. 8's one-to-one greedy choice) makes the new population.
3. MADDPG updates x_PG from the buffer (MRPM, MRPM-we, MADDPG).
4. Elite selection (MRPM): x_e, for each slot the actor with the best F_m, replaces the
   second-worst team; x_PG replaces the worst (MRPM-we: x_PG only).
5. DE mutation and crossover make the next trials (Eqs. 7-8).

MADDPG alone runs steps 1 (x_PG's episodes only) and 3; DE alone steps 1, 2 and 5. With
``train.equal_episodes`` (the default) MADDPG's x_PG plays, besides its own exploration
episodes, as many as the population plays in MRPM, so MADDPG, MRPM-we and MRPM get equal
environment steps as well as equal gradient updates per generation; DE plays the
population's 2 n_p K without x_PG's. Environment steps count every scene step of training
episodes (tests excluded), for every method alike.

The network inputs (``policies/features.py``) of every step are computed once, in the
rollout, for the whole batch: the population and x_PG act on them, and the buffer stores
them with each row, so no update recomputes them.
"""

from __future__ import annotations

import math
import time

import torch
from torch import Tensor

from .. import rng
from ..config import Config
from ..policies.features import ObservationFeatures
from ..policies.networks import TeamActors, compose_flat, population_policy
from ..rewards import variant_reward
from ..scene import MRPE
from ..scene.rollout import EpisodeResults, play
from . import de
from .buffer import Batch
from .elite import replace_weakest, select_elites
from .maddpg import MADDPG
from .returns import at_horizon, n_step_transitions

POPULATION_METHODS = ("mrpm", "mrpm-we", "de")
GRADIENT_METHODS = ("mrpm", "mrpm-we", "maddpg")
_TEST_SEEDS = 1 << 31  # test episodes use episode indices from here, after training's


class Trainer:
    """All learner state of one run; ``step()`` plays one generation and returns its
    metrics; ``state_dict()`` / ``load_state_dict()`` make it resumable bit for bit."""

    def __init__(self, cfg: Config, device: torch.device):
        self.cfg, self.device = cfg, device
        self.method = cfg.train.method
        self.env = MRPE(cfg.scene, device)
        self.features = ObservationFeatures.from_config(cfg.scene, cfg.net, device)
        if cfg.train.compile:
            self.features.compile_inputs()
        self.gen = torch.Generator().manual_seed(cfg.train.seed)  # every learner draw
        self.uses_pop = self.method in POPULATION_METHODS
        self.uses_pg = self.method in GRADIENT_METHODS
        self.P = cfg.de.population if self.uses_pop else 0
        self.de_params = de.DEParams.from_config(cfg.de)
        if self.uses_pop:
            # parents and trials live in one stacked module of 2P teams: one forward pass
            self.pop_actors = TeamActors.from_config(2 * self.P, cfg.scene, cfg.net, device,
                                                     self.gen, self.features)
            self.pop = self.pop_actors.flat()[: self.P].clone()
            self.trial = de.ask(self.pop, self.gen, self.de_params)
            self.pop_actors.load_flat(torch.cat([self.pop, self.trial]))
        # x_PG's exploration episodes per generation; MADDPG alone, with train.equal_episodes,
        # also plays the 2 P K episodes that MRPM's parents and trials play
        self.pg_episodes = cfg.maddpg.episodes_per_generation if self.uses_pg else 0
        if self.method == "maddpg" and cfg.train.equal_episodes:
            self.pg_episodes += 2 * cfg.de.population * cfg.train.episodes_per_team
        if self.uses_pg:
            self.pg = MADDPG(cfg.scene, cfg.net, cfg.maddpg, device, self.gen)
        self.generation = 0
        self.env_steps = 0
        self.grad_updates = 0
        self.wall_time = 0.0
        self.tests = 0
        self.best: Tensor | None = None  # x*: the team with the best test fitness so far
        self.best_test_fitness = -math.inf
        self.best_test_success = math.nan
        self._last_fitness: Tensor | None = None  # the selected population's fitness

    # ------------------------------------------------------------------ one generation
    def step(self) -> dict[str, float | Tensor]:
        t0 = time.perf_counter()
        cfg, g, K, P = self.cfg, self.generation, self.cfg.train.episodes_per_team, self.P
        n_pop = 2 * P * K
        n_pg = self.pg_episodes
        fresh = rng.train_seeds(cfg.train.seed, g * (P * K + n_pg), P * K + n_pg, self.device)
        seeds = torch.cat([fresh[: P * K].repeat(2), fresh[P * K:]])  # trial i = parent i's

        inputs: list[tuple[Tensor, Tensor | None]] = []  # every step's network inputs
        res = play(self.env, self._rollout_policy(n_pop, inputs), seeds, cfg.reward,
                   record=self.uses_pg)
        self.env_steps += int(res.final_state.end_step.sum())
        row: dict[str, float | Tensor] = {}
        if self.uses_pg:
            self._store_transitions(res, inputs)
            row.update(self._pg_metrics(res, n_pop))
        else:
            row.update(pg_fitness=math.nan, pg_reward_full=math.nan, pg_success_rate=math.nan)
        if self.uses_pop:
            row.update(self._evolve(res, n_pop))
        else:
            row.update(fitness_max=row["pg_fitness"], fitness_mean=row["pg_fitness"],
                       reward_full_mean=row["pg_reward_full"],
                       reward_mean=float(res.team_reward.mean()),
                       train_success_rate=row["pg_success_rate"], de_accept_rate=math.nan,
                       member_fitness_max=res.member_fitness.mean(0).cpu())
        row.update(self._update_pg())

        return self._end_generation(row, t0)

    def _end_generation(self, row: dict, t0: float) -> dict[str, float | Tensor]:
        """Count the generation, test every train.test_every-th, and complete its metrics
        row with the test values and the counters (``t0``: when the generation began)."""
        g = self.generation
        self.generation += 1
        test = self.test() if self.generation % self.cfg.train.test_every == 0 else None
        row.update(test_success_rate=test[0] if test else math.nan,
                   test_fitness=test[1] if test else math.nan,
                   test_damaged=test[2] if test else math.nan,
                   best_test_fitness=self.best_test_fitness,
                   best_test_success_rate=self.best_test_success)
        self.wall_time += time.perf_counter() - t0
        row.update(generation=g, env_steps=self.env_steps, grad_updates=self.grad_updates,
                   wall_time=self.wall_time)
        return row

    def _rollout_policy(self, n_pop: int, record: list):
        """The scene policy of one generation: the network inputs of the whole batch once per
        step (appended to ``record``), the population's teams (noise-free) on the first
        ``n_pop`` episodes, x_PG with per-episode exploration noise on the rest."""
        n_pg = self.pg_episodes
        noise = self.pg.noise_scales(n_pg, self.gen) if n_pg else None

        def policy(state, obs: Tensor) -> Tensor:
            x, frame = self.features.inputs(obs)  # (B, n_def, F), (B, n_def, fd) or None
            record.append((x, frame))
            cut = lambda t, rows: None if t is None else t[rows]  # noqa: E731
            parts = []
            if n_pop:
                P2 = self.pop_actors.n_teams
                shape = (P2, n_pop // P2) + x.shape[1:]
                fr = cut(frame, slice(None, n_pop))
                a = self.pop_actors.act(x[:n_pop].reshape(shape),
                                        None if fr is None else fr.reshape(shape[:3] + fr.shape[-1:]))
                parts.append(a.reshape(n_pop, *a.shape[2:]))
            if obs.shape[0] > n_pop:
                parts.append(self.pg.explore(x[n_pop:], cut(frame, slice(n_pop, None)), self.gen,
                                             noise))
            return torch.cat(parts)

        return policy

    def _transitions(self, res: EpisodeResults, record: list) -> tuple[Tensor, ...]:
        """Every live step of every recorded episode as buffer rows (ReplayBuffer.add's
        arguments), with its hindsight-final reward summed over ``maddpg.n_step`` steps and
        the network inputs the rollout computed (``record``: one (inputs, frame) per step
        played; those of the final observation are computed here)."""
        rec, terms, pg_cfg = res.record, res.terms, self.cfg.maddpg
        reward = variant_reward(terms, self.cfg.reward.variant)  # (B, K, n_def)
        live = terms.mask.any(-1)  # (B, K): steps with a running defender
        last = self.features.inputs(rec.obs[:, -1])
        x = torch.stack([r[0] for r in record] + [last[0]], 1)  # (B, K+1, n_def, F)
        reward, next_x, done, horizon = n_step_transitions(
            x, reward, rec.terminal, live, pg_cfg.n_step, pg_cfg.gamma)
        actions = rec.actions
        frames = None
        if last[1] is not None:
            frames = torch.stack([r[1] for r in record] + [last[1]], 1)  # (B, K+1, n_def, fd)
            actions = self.features.commands.to_ego(actions, frames[:, :-1])  # as critics see them
        return Batch(x[:, :-1][live], actions[live], reward[live], next_x[live], done[live],
                     terms.mask[live].float(), horizon[live],
                     None if frames is None else frames[:, :-1][live],
                     None if frames is None else at_horizon(frames, horizon)[live])

    def _store_transitions(self, res: EpisodeResults, record: list) -> None:
        self.pg.buffer.add(self._transitions(res, record))

    def _pg_metrics(self, res: EpisodeResults, n_pop: int) -> dict[str, float]:
        return {"pg_fitness": float(res.team_fitness[n_pop:].mean()),
                "pg_reward_full": float(res.team_reward_full[n_pop:].mean()),
                "pg_success_rate": float(res.success[n_pop:].float().mean())}

    def _evolve(self, res: EpisodeResults, n_pop: int) -> dict[str, float | Tensor]:
        """DE selection, elite selection (MRPM / MRPM-we) and the next trials."""
        P, K, nd = self.P, self.cfg.train.episodes_per_team, self.cfg.scene.n_def
        fit = res.team_fitness[:n_pop].reshape(2 * P, K).mean(1)
        member = res.member_fitness[:n_pop].reshape(2 * P, K, nd).mean(1)
        accept = de.accept(fit[:P], fit[P:])
        pop, fit_sel = de.tell(self.pop, fit[:P], self.trial, fit[P:])
        member_sel = torch.where(accept[:, None], member[P:], member[:P])
        metrics = {"fitness_max": float(fit_sel.max()), "fitness_mean": float(fit_sel.mean()),
                   "member_fitness_max": member_sel.amax(0).cpu(),
                   "reward_full_mean": float(res.team_reward_full[:n_pop].mean()),
                   "reward_mean": float(res.team_reward[:n_pop].mean()),
                   "train_success_rate": float(res.success[:n_pop].float().mean()),
                   "de_accept_rate": float(accept.float().mean())}
        self._last_fitness = fit_sel
        if self.uses_pg and (self.generation + 1) % self.cfg.train.sync_every == 0:
            choice = select_elites(member_sel, fit_sel)
            x_e = compose_flat(pop, nd, choice.best_per_slot) if self.method == "mrpm" else None
            pop = replace_weakest(pop, choice, x_e, self.pg.actor.flat()[0])
            unmeasured = [choice.worst] + ([choice.second_worst] if x_e is not None else [])
            self._last_fitness = fit_sel.clone()
            self._last_fitness[unmeasured] = -math.inf  # inserted teams have no fitness yet
        self.pop = pop
        self.trial = de.ask(pop, self.gen, self.de_params)
        self.pop_actors.load_flat(torch.cat([self.pop, self.trial]))
        return metrics

    def _update_pg(self) -> dict[str, float]:
        if not self.uses_pg or len(self.pg.buffer) < max(self.cfg.maddpg.warmup, 1):
            return {"critic_loss": math.nan, "actor_loss": math.nan}
        n = self.cfg.maddpg.updates_per_generation
        losses = self.pg.updates(n, self.gen)
        self.grad_updates += n
        if not losses:
            return {"critic_loss": math.nan, "actor_loss": math.nan}
        return {k: _mean([d[k] for d in losses]) for k in ("critic_loss", "actor_loss")}

    # ------------------------------------------------------------------ tests and x*
    def candidates(self) -> Tensor:
        """Teams that may become x*: the population's best by its last measured fitness
        (all of it before any) and x_PG: (C, D)."""
        teams = []
        if self.uses_pop:
            if self._last_fitness is not None:
                teams.append(self.pop[int(self._last_fitness.argmax())][None])
            else:
                teams.append(self.pop)
        if self.uses_pg:
            teams.append(self.pg.actor.flat())
        return torch.cat(teams)

    def test(self) -> tuple[float, float, float]:
        """Noise-free test episodes of every candidate on shared fresh seeds; the best by
        mean F_T may become x*. Returns that candidate's (SR, mean F_T, mean damaged
        intruders)."""
        cfg, n = self.cfg, self.cfg.train.test_episodes
        teams = self.candidates()
        actors = TeamActors.from_config(teams.shape[0], cfg.scene, cfg.net, self.device,
                                        features=self.features)
        actors.load_flat(teams)
        seeds = rng.train_seeds(cfg.train.seed, _TEST_SEEDS + self.tests * n, n, self.device)
        self.tests += 1
        res = play(self.env, population_policy(actors), seeds.repeat(teams.shape[0]), cfg.reward)
        fit = res.team_fitness.reshape(-1, n).mean(1)
        sr = res.success.reshape(-1, n).float().mean(1)
        damaged = res.damaged_intruders.reshape(-1, n).float().mean(1)
        k = int(fit.argmax())
        if float(fit[k]) > self.best_test_fitness:
            self.best = teams[k].clone()
            self.best_test_fitness, self.best_test_success = float(fit[k]), float(sr[k])
        return float(sr[k]), float(fit[k]), float(damaged[k])

    def best_team(self) -> Tensor:
        """x* (D,); before the first test, the first candidate (reading it changes nothing,
        so checkpoints never alter the run)."""
        return self.best if self.best is not None else self.candidates()[0]

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        state = {"generation": self.generation, "env_steps": self.env_steps,
                 "grad_updates": self.grad_updates, "wall_time": self.wall_time,
                 "tests": self.tests, "rng": self.gen.get_state(), "best": self.best,
                 "best_test_fitness": self.best_test_fitness,
                 "best_test_success": self.best_test_success,
                 "last_fitness": self._last_fitness}
        if self.uses_pop:
            state.update(pop=self.pop, trial=self.trial)
        if self.uses_pg:
            state["pg"] = self.pg.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        for key in ("generation", "env_steps", "grad_updates", "wall_time", "tests", "best",
                    "best_test_fitness", "best_test_success"):
            setattr(self, key, state[key])
        self._last_fitness = state["last_fitness"]
        self.gen.set_state(state["rng"])
        if self.uses_pop:
            self.pop = state["pop"].to(self.device)
            self.trial = state["trial"].to(self.device)
            self.pop_actors.load_flat(torch.cat([self.pop, self.trial]))
        if self.uses_pg:
            self.pg.load_state_dict(state["pg"])


def _mean(values: list[float]) -> float:
    """The mean of the values that are not NaN (an actor skipped by maddpg.policy_delay
    reports NaN); NaN when none is."""
    kept = [v for v in values if not math.isnan(v)]
    return sum(kept) / len(kept) if kept else math.nan
