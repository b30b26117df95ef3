"""A curriculum over team sizes (``train.curriculum``; not in the paper; anchor: the
Evolutionary Population Curriculum of Long et al., ICLR 2020, which grew attention-based
MADDPG teams by stages).

One team is trained over stages, each a case (NvM) played in the run's own scene and
rewards at that case's team sizes (so fitness, rewards and tests are the case's), in
order, the last one the run's case. After every generation the loop asks ``moves_on``:
a stage that is not the last ends at the first test whose SR reaches its
``success_rate``, or once the stage has played ``max_env_steps`` env steps, whichever
comes first. Env steps are the same on every machine, so a resumed run moves on where a
run in one go does.

At a change of stage the learner keeps its state (``next_stage`` of each learner):
every network of the entity encoder has the same size in every case, and the defender
slots are mapped as ``mrpm evaluate --case`` maps them: slot k of the new team takes the
actor (and its optimiser moments) of slot k mod n_def of the old one. DE's population
and trials, x_PG, its targets and critics, PPO's actor and critics carry over;
the replay buffer, whose rows have the old case's shapes, starts empty again (MADDPG
waits ``maddpg.warmup`` rows before its first update of the stage). x* and its test
fitness start again with the stage: fitness is not comparable across cases.
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch
from torch import Tensor

from ..config import Config, StageConfig, parse_case


def stage_config(cfg: Config, stage: int) -> Config:
    """The config of one stage: the run's, at the stage's team sizes, with no curriculum
    (``cfg`` itself without one)."""
    if not cfg.train.curriculum:
        return cfg
    n_def, n_int = parse_case(cfg.train.curriculum[stage].case)
    return replace(cfg, scene=replace(cfg.scene, n_def=n_def, n_int=n_int),
                   train=replace(cfg.train, curriculum=())).validate()


def moves_on(stage: StageConfig, last: bool, stage_env_steps: int, test_sr: float) -> bool:
    """Whether the run leaves ``stage`` after a generation: never from the last; else when
    the generation's test SR (NaN without a test) reached ``stage.success_rate``, or the
    stage's env steps reached ``stage.max_env_steps`` (0: no such rule)."""
    if last:
        return False
    passed = stage.success_rate > 0 and not math.isnan(test_sr) and test_sr >= stage.success_rate
    return passed or 0 < stage.max_env_steps <= stage_env_steps


def slot_index(n_old: int, n_new: int, groups: int = 1, device=None) -> Tensor:
    """Rows of ``groups`` stacked teams of n_old slots (team-major) for teams of n_new:
    team g's slot k reads row g n_old + k mod n_old."""
    k = torch.arange(n_new, device=device) % n_old
    return (torch.arange(groups, device=device)[:, None] * n_old + k).reshape(-1)


def take_slots(t: Tensor, index: Tensor, axis: int = 0, offset: int = 0,
               size: int | None = None) -> Tensor:
    """``t`` with its block [offset, offset + size) along ``axis`` (default: the whole
    axis) replaced by the rows ``offset + index`` of that block."""
    size = t.shape[axis] - offset if size is None else size
    head, _, tail = t.split([offset, size, t.shape[axis] - offset - size], axis)
    return torch.cat([head, t.index_select(axis, offset + index.to(t.device)), tail], axis)


def resized_adam(state: dict, maps: list) -> dict:
    """An Adam ``state_dict`` whose moments follow the parameters: ``maps[i]`` turns
    parameter i's tensors (its moments) into the new ones (None: kept as they are)."""
    out = {"param_groups": state["param_groups"], "state": {}}
    for i, moments in state["state"].items():
        fn = maps[i]
        out["state"][i] = {k: fn(v) if fn is not None and v.dim() > 0 else v
                           for k, v in moments.items()}
    return out
