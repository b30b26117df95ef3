"""The scripted defenders' settings files: ``assign``'s settings and ``lookahead``'s
variants per case, in ``presets/scripted/``.

A file holds::

    assign: {slack_cap: 4.0, ...}      # assign's settings (missing keys: its code defaults)
    lookahead:
      variants:                        # ordered; each over the assign settings above
        - {}                           # assign itself
        - {slack_cap: 16.0, hold_radii: [40.0]}

``scripted.settings`` in a config names a file; empty, the case's own
``presets/scripted/<NvM>.yaml`` is used, or ``default.yaml`` for cases without one.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import yaml

from ..config import PRESETS_DIR, Config, ConfigError
from ..errors import echo
from ..paths import check_path
from .assign import Assign

__all__ = ["SETTINGS_DIR", "assign_settings", "load_settings", "settings_path"]

SETTINGS_DIR = PRESETS_DIR / "scripted"
_PARAMS = {name: p.default for name, p in inspect.signature(Assign.__init__).parameters.items()
           if name not in ("self", "scene_cfg")}


def settings_path(cfg: Config) -> Path:
    """The settings file ``cfg`` uses (``scripted.settings``, or the case's shipped one)."""
    if cfg.scripted.settings:
        path = check_path(cfg.scripted.settings, "scripted.settings")
        if not path.is_file():
            raise ConfigError(f"scripted.settings: no such file {echo(path)}")
        return path
    own = SETTINGS_DIR / f"{cfg.scene.case}.yaml"
    return own if own.is_file() else SETTINGS_DIR / "default.yaml"


def assign_settings(data, where: str) -> dict:
    """``data`` checked as a mapping of ``assign`` settings: known names, values of the
    kind of each default (numbers, a list of numbers or one number for the tuples, text,
    integers); ConfigError (one line) otherwise."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping of assign settings")
    out = {}
    for key, value in data.items():
        if key not in _PARAMS:
            raise ConfigError(f"{where}: unknown assign setting '{echo(str(key))}' "
                              f"(known: {', '.join(_PARAMS)})")
        out[key] = _coerce(value, _PARAMS[key], f"{where}.{key}")
    return out


def _coerce(value, default, where: str):
    number = (int, float)
    if isinstance(default, tuple):
        items = value if isinstance(value, (list, tuple)) else [value]
        if not all(isinstance(v, number) and not isinstance(v, bool) for v in items):
            raise ConfigError(f"{where} must be a number or a list of numbers")
        return tuple(float(v) for v in items)
    if isinstance(default, bool) or isinstance(default, str):
        if not isinstance(value, type(default)):
            raise ConfigError(f"{where} must be {type(default).__name__}, got {echo(repr(value))}")
        return value
    if isinstance(default, int) or default is None:  # max_chain: an integer or null
        if value is None and default is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {echo(repr(value))}")
        return value
    if isinstance(value, bool) or not isinstance(value, number):
        raise ConfigError(f"{where} must be a number, got {echo(repr(value))}")
    return float(value)


def load_settings(cfg: Config) -> dict:
    """``{"assign": {...}, "lookahead": {"variants": [...], "replan_every": n}}`` for
    ``cfg``, every value checked (ConfigError, one line)."""
    path = settings_path(cfg)
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, ValueError, RecursionError):
        raise ConfigError(f"{echo(path)} is not valid YAML") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {echo(path)}: {exc.strerror or exc}") from None
    data = {} if data is None else data
    if not isinstance(data, dict) or set(data) - {"assign", "lookahead"}:
        raise ConfigError(f"{echo(path)} must be a mapping with the keys assign and lookahead")
    assign = assign_settings(data.get("assign"), f"{path.name}: assign")
    look = data.get("lookahead") or {}
    if not isinstance(look, dict) or set(look) - {"variants"}:
        raise ConfigError(f"{echo(path)}: lookahead must be a mapping with the key variants")
    variants = look.get("variants") or [{}]
    if not isinstance(variants, list):
        raise ConfigError(f"{echo(path)}: lookahead.variants must be a list of mappings")
    variants = [assign_settings(v, f"{path.name}: lookahead.variants[{i}]")
                for i, v in enumerate(variants)]
    return {"assign": assign, "lookahead": {"variants": variants,
                                            "replan_every": cfg.scripted.replan_every}}
