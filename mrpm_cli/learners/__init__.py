"""Learners: DE (de.py), the replay buffer (buffer.py), elite selection (elite.py).

MADDPG and the MRPM generation loop (SPEC §4) build on these.
"""

from .buffer import Batch, ReplayBuffer
from .de import DEParams, accept, ask, init_population, tell
from .elite import EliteChoice, replace_weakest, select_elites

__all__ = ["Batch", "DEParams", "EliteChoice", "ReplayBuffer", "accept", "ask",
           "init_population", "replace_weakest", "select_elites", "tell"]
