"""The registry of scripted (hand-made) defenders: their names and one way to build them.

- ``static``, ``drift``, ``greedy``: ``defenders.py``;
- ``assign``, the strongest, coordinated by plan enumeration: ``assign.py``;
- ``lookahead``, the scene's ceiling, which plays assign variants forward in the scene:
  ``lookahead.py``; the settings files of both: ``settings.py``;
- the intercept-time geometry and the action mapping they share: ``intercept.py``.
"""

from __future__ import annotations

from ..config import Config, SceneConfig
from .assign import Assign
from .defenders import Drift, Greedy, Scripted, Static
from .lookahead import Lookahead

__all__ = ["SCRIPTED", "make_scripted", "scripted_for"]

SCRIPTED: dict[str, type] = {"static": Static, "drift": Drift, "greedy": Greedy,
                             "assign": Assign, "lookahead": Lookahead}


def make_scripted(name: str, scene_cfg: SceneConfig, **kwargs) -> Scripted:
    """The scripted policy ``name`` for ``scene_cfg``; KeyError names the known ones."""
    try:
        cls = SCRIPTED[name]
    except KeyError:
        raise KeyError(f"unknown scripted policy {name!r} (known: {', '.join(SCRIPTED)})") \
            from None
    return cls(scene_cfg, **kwargs)


def scripted_for(name: str, cfg: Config) -> Scripted:
    """The scripted policy ``name`` for ``cfg``'s scene with the settings of its settings
    file (``scripted.settings``): ``assign``'s, or ``lookahead``'s variants over them."""
    from .settings import load_settings

    if name not in ("assign", "lookahead"):
        return make_scripted(name, cfg.scene)
    settings = load_settings(cfg)
    if name == "assign":
        return make_scripted(name, cfg.scene, **settings["assign"])
    return make_scripted(name, cfg.scene, assign=settings["assign"], **settings["lookahead"])
