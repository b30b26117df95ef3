"""A run folder's config and its best team x*, as a team of actors or a scene policy:
what evaluation, export, figures and a start from another run (``ppo.init_from``) read.
Imports nothing of the learners, so a learner may use it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch
import yaml

from ..config import Config, ConfigError, apply_override, from_dict, parse_case, without_retired
from ..errors import echo
from ..paths import check_path
from ..policies.features import ObservationFeatures
from ..policies.networks import TeamActors, resize_teams, team_policy
from ..policies.plan import PlanCommands
from ..policies.settings import settings_path
from .checkpoint import CheckpointError
from .folder import folder_kind

BEST = "best_team.pt"


def check_run_folder(run_dir: Path, what: str = "RUN") -> Path:
    """``run_dir`` if it is a training run's folder, else ConfigError (one line)."""
    run_dir = check_path(run_dir, what)
    kind = folder_kind(run_dir)
    if kind is None:
        raise ConfigError(f"{echo(run_dir)} is not a run folder: it does not exist")
    if kind == "file":
        raise ConfigError(f"{echo(run_dir)} is not a run folder: it is a file")
    if kind != "train" or not (run_dir / "config.yaml").is_file():
        held = {"evaluate-baseline": " (it holds an evaluation)",
                "evaluate-run": " (it holds an evaluation)",
                "sweep": " (it is a sweep: give one of the folders in its runs/)",
                "tune": " (it is a tuning study: give one of the folders in its runs/)"}.get(kind, "")
        raise ConfigError(f"{echo(run_dir)} is not a run folder{held}")
    return run_dir


def load_run_config(run_dir: Path) -> Config:
    """The resolved config of an existing run folder (a training run's or an
    evaluation's; ``check_run_folder`` first where a training run is needed)."""
    run_dir = check_path(run_dir, "run folder")
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{echo(run_dir)} is not a run folder (no config.yaml)")
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, OSError, ValueError, RecursionError):
        raise ConfigError(f"{echo(path)} is not readable YAML") from None
    try:
        return from_dict(without_retired(data)).validate()
    except ConfigError as exc:
        raise ConfigError(f"{echo(path)}: {exc}") from None


def best_team_policy(run_dir: Path, device: torch.device, overrides=(), case: str | None = None,
                     dtype: torch.dtype = torch.float32):
    """A run's config (with ``section.key=value`` overrides, and in another ``case`` if
    given) and x* as a noise-free scene policy, its actors in ``dtype`` (the scene's). In a
    case with other team sizes (entity encoder only) defender slot k plays the run's actor
    k mod n_def."""
    cfg, actors = best_team_actors(run_dir, device, overrides, case, dtype)
    return cfg, team_policy(actors, 0)


def best_team_actors(run_dir: Path, device: torch.device, overrides=(),
                     case: str | None = None, dtype: torch.dtype = torch.float32
                     ) -> tuple[Config, TeamActors]:
    """``best_team_policy``'s config and x* as one team of actors (``TeamActors(1, ...)``)."""
    cfg, team = load_best_team(run_dir, device)
    n_trained = cfg.scene.n_def
    if case is not None:
        n_def, n_int = parse_case(case)
        if (n_def, n_int) != (cfg.scene.n_def, cfg.scene.n_int) and cfg.net.encoder != "entity":
            raise ConfigError(f"{run_dir} was trained on {cfg.scene.case} with net.encoder "
                              f"{cfg.net.encoder}: only an entity encoder plays another case")
        if cfg.net.action == "plan" and not cfg.scripted.settings:
            # a plan-level team keeps the controllers (modes) it was trained with
            cfg = replace(cfg, scripted=replace(cfg.scripted, settings=str(settings_path(cfg))))
        cfg = replace(cfg, scene=replace(cfg.scene, n_def=n_def, n_int=n_int))
    for assignment in overrides:
        cfg = apply_override(cfg, assignment)
    cfg = cfg.validate()
    team = resize_teams(team, n_trained, cfg.scene.n_def)
    features = ObservationFeatures.from_config(cfg.scene, cfg.net, device)
    actors = TeamActors.from_config(1, cfg.scene, cfg.net, device, features=features,
                                    plan=PlanCommands.from_config(cfg, features))
    try:
        actors.load_flat(team.reshape(1, -1).to(device))
    except (ValueError, RuntimeError):
        raise ConfigError(f"{run_dir}/{BEST} does not fit the run's networks") from None
    return cfg, actors.to(dtype)


def load_best_team(run_dir: Path, device: torch.device) -> tuple[Config, torch.Tensor]:
    """A finished (or checkpointed) run's config and x* (D,)."""
    cfg = load_run_config(check_run_folder(run_dir))
    path = run_dir / BEST
    if not path.is_file():
        raise ConfigError(f"{run_dir} has no {BEST} yet (it is written at each checkpoint)")
    try:
        state = torch.load(path, map_location=device, weights_only=False)
        team, n_def = state["team"], int(state.get("n_def", cfg.scene.n_def))
        # a curriculum's x* of an earlier stage, as a team of the run's case
        team = resize_teams(team, n_def, cfg.scene.n_def)
    except Exception as exc:  # any unreadable file is the user's to fix, not a traceback
        raise CheckpointError(f"{path} is corrupt or unreadable ({type(exc).__name__})") from None
    return cfg, team
