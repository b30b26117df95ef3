"""Playing many episodes with a fixed policy and summarising them (SPEC §5)."""

from __future__ import annotations

import math
import queue
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from . import rng
from .config import Config, ConfigError
from .progress import progress_bar
from .scene import MRPE
from .scene.rollout import EpisodeResults, Policy, play

# Per-episode metrics stored in eval.h5, in this order.
EPISODE_COLUMNS = ("seed", "success", "damaged_intruders", "arrived_intruders",
                   "surviving_defenders", "completion_time", "team_fitness",
                   "team_reward_full", "team_reward", "member_fitness")


def scripted_policy(name: str, cfg: Config):
    """The scripted defender ``name`` for ``cfg`` (its scene and scripted settings), or
    ConfigError (one line) when it cannot play it (``assign`` enumerates its plans and
    refuses cases with too many; a settings file with an unknown or invalid value)."""
    from .policies.scripted import scripted_for

    try:
        return scripted_for(name, cfg)
    except (KeyError, ValueError) as exc:
        raise ConfigError(str(exc).strip("'\"")) from None


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return (low, high)


@dataclass(frozen=True)
class Paired:
    """Two policies on the same episodes: ``a_only`` episodes won by a alone, ``b_only`` by
    b alone, of ``episodes``; the SR difference a - b with its 95 % interval, and the exact
    McNemar test's two-sided p-value (a binomial test of the discordant episodes)."""

    episodes: int
    a_only: int
    b_only: int
    difference: float
    ci_low: float
    ci_high: float
    p_value: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def paired_test(a: np.ndarray, b: np.ndarray, z: float = 1.959963984540054) -> Paired:
    """McNemar's exact test and the paired SR difference of two success arrays over the
    same episodes (the interval: the normal one of the paired difference)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    if a.shape != b.shape:
        raise ValueError(f"paired episodes differ in number: {a.shape} and {b.shape}")
    n = int(a.size)
    a_only, b_only = int((a & ~b).sum()), int((~a & b).sum())
    d = a_only + b_only
    k = min(a_only, b_only)
    # P(X <= k) for X ~ Binomial(d, 1/2), summed in log space (d reaches thousands)
    tail = sum(math.exp(math.lgamma(d + 1) - math.lgamma(i + 1) - math.lgamma(d - i + 1)
                        - d * math.log(2)) for i in range(k + 1)) if d else 1.0
    diff = (a_only - b_only) / n if n else 0.0
    half = z * math.sqrt(max(d - (a_only - b_only) ** 2 / n, 0.0)) / n if n else 0.0
    return Paired(n, a_only, b_only, diff, diff - half, diff + half, min(1.0, 2 * tail))


def episode_columns(results: EpisodeResults) -> dict[str, np.ndarray]:
    """The per-episode metrics of one batch as numpy columns."""
    return {
        "seed": results.seeds.cpu().numpy(),
        "success": results.success.cpu().numpy(),
        "damaged_intruders": results.damaged_intruders.to(torch.int16).cpu().numpy(),
        "arrived_intruders": results.arrived_intruders.to(torch.int16).cpu().numpy(),
        "surviving_defenders": results.surviving_defenders.to(torch.int16).cpu().numpy(),
        "completion_time": results.completion_time.float().cpu().numpy(),
        "team_fitness": results.team_fitness.float().cpu().numpy(),
        "team_reward_full": results.team_reward_full.float().cpu().numpy(),
        "team_reward": results.team_reward.float().cpu().numpy(),
        "member_fitness": results.member_fitness.float().cpu().numpy(),
    }


@dataclass(frozen=True)
class Summary:
    """What `mrpm evaluate` reports."""

    episodes: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_damaged_intruders: float
    mean_surviving_defenders: float
    mean_completion_time: float
    mean_team_fitness: float
    mean_team_reward: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def summarise_columns(cols: dict[str, np.ndarray]) -> Summary:
    n = int(len(cols["success"]))
    wins = int(cols["success"].sum())
    low, high = wilson_interval(wins, n)
    return Summary(episodes=n, successes=wins, success_rate=wins / n, ci_low=low, ci_high=high,
                   mean_damaged_intruders=float(cols["damaged_intruders"].mean()),
                   mean_surviving_defenders=float(cols["surviving_defenders"].mean()),
                   mean_completion_time=float(cols["completion_time"].mean()),
                   mean_team_fitness=float(cols["team_fitness"].mean()),
                   mean_team_reward=float(cols["team_reward_full"].mean()))


def evaluate_policy(cfg: Config, make_policy: Callable[[MRPE], Policy], episodes: int,
                    seed: int, device: torch.device, quiet: bool = False,
                    label: str = "evaluate", dtype: torch.dtype = torch.float32,
                    workers: int = 1) -> tuple[Summary, dict[str, np.ndarray]]:
    """Play ``episodes`` held-out episodes (evaluation seed space) in batches of
    ``cfg.eval.batch_size`` with the scene in ``dtype``; returns the summary and every
    episode's metrics. ``workers`` > 1 plays that many batches at once, each on one torch
    thread and with its own ``make_policy(env)`` (a policy that remembers earlier steps
    must then be a fresh one per call); the results do not depend on it."""
    from .device import one_thread_each

    env = MRPE(cfg.scene, device, dtype=dtype)
    starts = range(0, episodes, cfg.eval.batch_size)
    workers = max(1, min(workers, len(starts)))
    policies: queue.SimpleQueue = queue.SimpleQueue()
    for _ in range(workers):
        policies.put(make_policy(env))

    def play_batch(start: int) -> dict[str, np.ndarray]:
        count = min(cfg.eval.batch_size, episodes - start)
        seeds = rng.eval_seeds(seed, start, count, device)
        policy = policies.get()  # one per worker at a time
        try:
            with torch.inference_mode():  # no autograd bookkeeping at all
                return episode_columns(play(env, policy, seeds, cfg.reward, compact=True))
        finally:
            policies.put(policy)

    parts: list[dict[str, np.ndarray]] = []
    wins = 0
    with progress_bar(label, episodes, quiet) as bar, one_thread_each(workers), \
            ThreadPoolExecutor(workers) as pool:
        for cols in (pool.map(play_batch, starts) if workers > 1 else map(play_batch, starts)):
            parts.append(cols)
            wins += int(cols["success"].sum())
            done = sum(len(p["success"]) for p in parts)
            bar.advance(len(cols["success"]), f"SR {wins / done:.2%}")
    merged = {k: np.concatenate([p[k] for p in parts]) for k in EPISODE_COLUMNS}
    return summarise_columns(merged), merged


def evaluate_into(folder: Path, cfg: Config, make_policy: Callable[[MRPE], Policy], name: str,
                  episodes: int, seed: int, device: torch.device,
                  quiet: bool = False, workers: int = 1) -> dict:
    """Evaluate (``workers``: ``evaluate_policy``'s), write every episode to
    ``folder/eval.h5`` (atomically) and return the report that ``mrpm evaluate --json``
    prints."""
    from .device import arithmetic_platform
    from .runs.folder import shown_path
    from .runs.h5 import write_atomic_table

    t0 = time.perf_counter()
    summary, cols = evaluate_policy(cfg, make_policy, episodes, seed, device, quiet,
                                    label=f"{name} {cfg.scene.case}", workers=workers)
    seconds = time.perf_counter() - t0
    platform = arithmetic_platform(device)
    path = write_atomic_table(folder / "eval.h5", cols, {
        "policy": name, "case": cfg.scene.case, "seed": seed, "episodes": episodes,
        "seconds": seconds, "platform": platform}, what="the evaluation episodes")
    return {"policy": name, "case": cfg.scene.case, "seed": seed, **summary.to_dict(),
            "seconds": round(seconds, 3), "platform": platform, "eval_file": shown_path(path)}
