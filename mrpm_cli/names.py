"""The names a config may refer to, in one registry that imports nothing.

``config.py`` checks a setting that names a learner, a reward variant or a scripted
defender against these tuples, and the command line lists them in its help; the modules
that implement them (``learners/trainer.py``, ``rewards.py``, ``policies/scripted.py``)
import ``config.py``, so config must not import them back (it did: the package's one
import circle). tests/test_names.py checks that each table carries exactly these names.
"""

METHODS = ("mrpm", "mrpm-we", "maddpg", "de", "mappo", "ippo", "dagger")  # learners (learners/)
VARIANTS = ("full", "u", "ur", "uc")  # reward variants of MRPM-II (rewards.VARIANTS)
SCRIPTED = ("static", "drift", "greedy", "assign", "lookahead")  # scripted defenders (policies/scripted.SCRIPTED)
