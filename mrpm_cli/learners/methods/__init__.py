"""One learner per method, each in its file (the protocol: ``learners/protocol.py``).
A new method is a new file here, its entry in ``LEARNERS`` and its name in ``names.py``."""

from __future__ import annotations

from .dagger import DAggerLearner
from .de import DELearner
from .maddpg import MADDPGLearner
from .mrpm import MRPMLearner
from .ppo import PPOLearner

LEARNERS = {"mrpm": MRPMLearner, "mrpm-we": MRPMLearner, "maddpg": MADDPGLearner,
            "de": DELearner, "mappo": PPOLearner, "ippo": PPOLearner, "dagger": DAggerLearner}

__all__ = ["DAggerLearner", "DELearner", "LEARNERS", "MADDPGLearner", "MRPMLearner", "PPOLearner"]
