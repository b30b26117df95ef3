"""Reading metrics.h5, with the columns of run folders written before each learner named
its own columns (``learners/protocol.py``) under today's names.

Those runs wrote one DE-shaped row for every method: MADDPG, MAPPO and IPPO copied x_PG's
(the policy's) episode values into the population's columns, MAPPO and IPPO wrote a mean
as ``fitness_max``, and the columns a method has no value for held NaN. Read through
``read_metrics``, such a file has the columns its method writes today, each with its old
values; the copies and the NaN columns are dropped. Runs from before ``train.curriculum``
read with a ``stage`` column of zeros.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .h5 import read_table

# old column -> today's name, or None: a copy of another column, or NaN throughout
_POPULATION = {"fitness_max": "pop_fitness_max", "fitness_mean": "pop_fitness_mean",
               "member_fitness_max": "pop_member_fitness_max",
               "reward_full_mean": "pop_reward_full", "reward_mean": "pop_reward",
               "train_success_rate": "pop_success_rate"}
_GRADIENT = {"fitness_max": None, "fitness_mean": None, "reward_full_mean": None,
             "train_success_rate": None, "de_accept_rate": None, "reward_mean": "pg_reward",
             "member_fitness_max": "pg_member_fitness"}
RENAMED = {"mrpm": _POPULATION, "mrpm-we": _POPULATION, "maddpg": _GRADIENT,
           "de": _POPULATION | dict.fromkeys(("pg_fitness", "pg_reward_full", "pg_success_rate",
                                              "critic_loss", "actor_loss")),
           "mappo": _GRADIENT, "ippo": _GRADIENT,
           "dagger": {"student_wins": None}}  # dagger.student_first, removed


def renamed_columns(columns, method: str) -> dict[str, str | None]:
    """For the ``columns`` of a run of ``method``: old name -> today's (None: dropped).
    Columns under today's names do not occur in the map and keep their names."""
    renames = RENAMED.get(method, {})
    return {c: renames[c] for c in columns if c in renames}


def read_metrics(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A metrics.h5's columns under today's names, and its attributes (strings decoded)."""
    cols, attrs = read_table(path)
    attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in attrs.items()}
    renames = renamed_columns(cols, str(attrs.get("method")))
    cols = {renames.get(k, k): v for k, v in cols.items() if renames.get(k, k) is not None}
    if "generation" in cols and "stage" not in cols:  # a run from before train.curriculum
        cols["stage"] = np.zeros_like(cols["generation"])
    return cols, attrs
