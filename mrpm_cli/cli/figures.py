"""`mrpm plot` (learning curves of runs and sweeps) and `mrpm replay` (one evaluation
episode drawn as a trajectory figure, optionally a GIF)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import ConfigError, with_eval
from ..errors import echo
from ..names import SCRIPTED
from ..progress import stderr
from .options import (Case, Device, Json, Preset, Seed, Set, emit_json, load_config,
                      setup_compute)

Threads = Annotated[Optional[int], typer.Option("--threads", min=1, help="torch intra-op threads (default 1: one episode's tensors are tiny).")]
FigureOut = Annotated[Optional[Path], typer.Option("--out", metavar="FILE", help="Figure file to write (.png; parent folders are created).")]


def plot(
    paths: Annotated[list[Path], typer.Argument(metavar="RUN_OR_SWEEP...", help="Run folders, or folders holding run folders anywhere below (a sweep).")],
    out: FigureOut = None,
    by: Annotated[str, typer.Option("--by", metavar="auto|method|variant|run", help="Curve per method (MRPM, MADDPG, ...), per reward variant (MRPM-full, MRPM-u, ...) or per run folder; auto: variant when one method has several, else method.")] = "auto",
    x: Annotated[str, typer.Option("--x", metavar="generation|env_steps|wall_time[,...]", help="x axis; several, comma-separated, give one row of panels each (wall_time in minutes).")] = "generation",
    window: Annotated[Optional[int], typer.Option("--smooth", min=1, metavar="ROWS", help="Rolling-mean window in rows (default: rows // 50; 1: none).")] = None,
    as_json: Json = False,
) -> None:
    """Learning curves like the paper's Figs. 4-7: (a) team reward R_T, (b) best team
    fitness F_T, (c) test success rate; one curve per group of runs (mean over seeds with a
    ±std band). Default --out: curves.png in the one folder given, else ./curves.png."""
    from ..figures import figure_target, find_runs, group_runs, plot_curves

    if out is not None:
        figure_target(out)
    runs = find_runs(paths)
    target = figure_target(out or (paths[0] / "curves.png" if len(paths) == 1
                                   else Path("curves.png")))
    groups = {label: len(r) for label, r in group_runs(runs, by).items()}
    path = plot_curves(runs, target, by, x, window)
    if as_json:
        emit_json({"figure": str(path), "runs": len(runs), "groups": groups})
    else:
        listing = ", ".join(f"{k} ({v})" for k, v in groups.items())
        stderr.print(f"{len(runs)} run(s): {listing}\nfigure written to {path}", highlight=False)


def replay(
    runs: Annotated[Optional[list[Path]], typer.Argument(metavar="RUN", help="Training run folders: replay each one's best team x* (noise-free).")] = None,
    baselines: Annotated[Optional[str], typer.Option("--baseline", metavar="NAME[,NAME...]", help=f"Scripted defenders too, or instead of runs: {', '.join(SCRIPTED)}.")] = None,
    case: Case = None,
    preset: Preset = None,
    overrides: Set = None,
    episode: Annotated[int, typer.Option("--episode", metavar="K", help="Evaluation episode K (the same episode K as `mrpm evaluate` plays).")] = 0,
    seed: Seed = 0,
    out: FigureOut = None,
    gif: Annotated[bool, typer.Option("--gif", help="Also write an animation, the figure's name with .gif (one team only).")] = False,
    device: Device = "cpu",
    threads: Threads = None,
    as_json: Json = False,
) -> None:
    """Play one held-out evaluation episode with a run's best team or scripted defenders
    and draw it like the paper's Figs. 8-9: every path, interceptions, arrivals, damaged
    defenders. Several runs and baselines play the same episode, one panel each, in one
    figure (the runs must share one scene; baselines then play in it). Default --out:
    RUN/replay-ep<K>.png for one run, else runs/replay-<baseline or case>-ep<K>.png."""
    from .. import rng
    from ..evaluation import scripted_policy
    from ..figures import (animate_episode, episode_trace, figure_target, plot_episode,
                           plot_episodes)
    from ..runs.folder import runs_dir
    from ..runs.training import best_team_policy, check_run_folder
    from ..scene import MRPE
    from ..scene.rollout import play

    runs = list(runs or [])
    names = [b.strip() for b in baselines.split(",")] if baselines is not None else []
    if not runs and not names:
        raise ConfigError("give a RUN folder or --baseline NAME")
    for name in names:
        if name not in SCRIPTED:
            raise ConfigError(f"unknown baseline '{echo(name)}' (known: {', '.join(SCRIPTED)})")
    if gif and len(runs) + len(names) > 1:
        raise ConfigError("--gif animates one team: give one RUN or one --baseline")
    if not 0 <= episode < 1 << 32:
        raise ConfigError(f"--episode must be in 0..{(1 << 32) - 1}, not {episode}")
    if runs and (case is not None or preset is not None):
        raise ConfigError("a RUN is replayed in its own scene: --case and --preset do "
                          "not apply (use --set to change a field)")
    runs = [check_run_folder(run) for run in runs]
    if out is not None:
        figure_target(out)
        if gif and out.with_suffix(".gif").is_dir():
            raise ConfigError(f"{echo(out.with_suffix('.gif'))} is a folder")
    dev = setup_compute(device, threads or 1)
    teams = []  # (name, policy)
    cfg = None
    for run in runs:
        run_cfg, policy = best_team_policy(run, dev, overrides or ())
        if cfg is not None and run_cfg.scene != cfg.scene:
            raise ConfigError(f"{run} has another scene than {runs[0]}: runs replayed "
                              f"together must share one scene")
        cfg = cfg or run_cfg
        teams.append((run.name, policy))
    cfg = cfg or load_config(preset, case, overrides)
    with_eval(cfg, seed=seed)  # --seed checked as eval.seed
    teams += [(name, scripted_policy(name, cfg)) for name in names]
    suffix = f"-ep{episode}" + (f"-s{seed}" if seed else "")
    if out is not None:
        target = out
    elif len(teams) == 1 and runs:
        target = runs[0] / f"replay{suffix}.png"
    elif len(teams) == 1:
        target = runs_dir() / f"replay-{names[0]}-{cfg.scene.case}{suffix}.png"
    else:
        target = runs_dir() / f"replay-{cfg.scene.case}{suffix}.png"
    target = figure_target(target)
    env = MRPE(cfg.scene, dev)
    seeds = rng.eval_seeds(seed, episode, 1, dev)
    traces = [episode_trace(play(env, policy, seeds, cfg.reward, record=True))
              for _, policy in teams]
    title = f"{cfg.scene.case}, evaluation episode {episode} (seed {seed})"
    if len(teams) == 1:
        figure = plot_episode(traces[0], cfg.scene, target, f"{teams[0][0]} on {title}")
    else:
        figure = plot_episodes(traces, [name for name, _ in teams], cfg.scene, target, title)
    animation = (animate_episode(traces[0], cfg.scene, target.with_suffix(".gif"),
                                 f"{teams[0][0]} on {title}") if gif else None)
    if as_json:
        panels = [{"name": name, **t.outcome()} for (name, _), t in zip(teams, traces)]
        single = traces[0].outcome() if len(traces) == 1 else {}
        emit_json({"figure": str(figure), "gif": str(animation) if animation else None,
                   **single, "panels": panels})
    else:
        lines = [f"{name}: {trace.caption().replace('$', '')}"
                 for (name, _), trace in zip(teams, traces)]
        lines.append(f"figure written to {figure}")
        if animation:
            lines.append(f"animation written to {animation}")
        stderr.print("\n".join(lines), highlight=False, soft_wrap=True)
