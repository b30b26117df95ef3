"""Learners: the generation loop (trainer.py) and the learner protocol (protocol.py); one
learner per method in methods/; the parts they are built of: DE's operators (de.py), the
replay buffer (buffer.py), elite selection (elite.py), MADDPG (maddpg.py), PPO (ppo.py) and
n-step returns and GAE (returns.py).
"""

from .buffer import Batch, ReplayBuffer
from .de import DEParams, accept, ask, init_population, tell
from .elite import EliteChoice, replace_weakest, select_elites

__all__ = ["Batch", "DEParams", "EliteChoice", "ReplayBuffer", "accept", "ask",
           "init_population", "replace_weakest", "select_elites", "tell"]
