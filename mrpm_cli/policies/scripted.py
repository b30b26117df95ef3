"""The registry of scripted (hand-made) defenders: their names and one way to build them.

- ``static``, ``drift``, ``greedy``: ``defenders.py``;
- ``assign``, the strongest, coordinated by plan enumeration: ``assign.py``;
- the intercept-time geometry and the action mapping they share: ``intercept.py``.
"""

from __future__ import annotations

from ..config import SceneConfig
from .assign import Assign
from .defenders import Drift, Greedy, Scripted, Static

__all__ = ["SCRIPTED", "make_scripted"]

SCRIPTED: dict[str, type] = {"static": Static, "drift": Drift, "greedy": Greedy,
                             "assign": Assign}


def make_scripted(name: str, scene_cfg: SceneConfig, **kwargs) -> Scripted:
    """The scripted policy ``name`` for ``scene_cfg``; KeyError names the known ones."""
    try:
        cls = SCRIPTED[name]
    except KeyError:
        raise KeyError(f"unknown scripted policy {name!r} (known: {', '.join(SCRIPTED)})") \
            from None
    return cls(scene_cfg, **kwargs)
