"""`mrpm plot` (learning curves of runs and sweeps) and `mrpm replay` (one evaluation
episode drawn as a trajectory figure, optionally a GIF)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import ConfigError
from ..policies.scripted import SCRIPTED
from ..progress import stderr
from .options import (Case, Device, Json, Preset, Seed, Set, emit_json, load_config,
                      setup_compute)

Threads = Annotated[Optional[int], typer.Option("--threads", min=1, help="torch intra-op threads (default 1: one episode's tensors are tiny).")]
FigureOut = Annotated[Optional[Path], typer.Option("--out", metavar="FILE", help="Figure file to write (.png; parent folders are created).")]


def plot(
    paths: Annotated[list[Path], typer.Argument(metavar="RUN_OR_SWEEP...", help="Run folders, or folders holding run folders anywhere below (a sweep).")],
    out: FigureOut = None,
    by: Annotated[str, typer.Option("--by", metavar="auto|method|variant", help="Curve per method (MRPM, MADDPG, ...) or per reward variant (MRPM-full, MRPM-u, ...); auto: variant when one method has several, else method.")] = "auto",
    x: Annotated[str, typer.Option("--x", metavar="generation|env_steps", help="x axis.")] = "generation",
    window: Annotated[Optional[int], typer.Option("--smooth", min=1, metavar="ROWS", help="Rolling-mean window in rows (default: rows // 50; 1: none).")] = None,
    as_json: Json = False,
) -> None:
    """Learning curves like the paper's Figs. 4-7: (a) team reward R_T, (b) best team
    fitness F_T, (c) test success rate; one curve per group of runs (mean over seeds with a
    ±std band). Default --out: curves.png in the one folder given, else ./curves.png."""
    from ..figures import find_runs, group_runs, plot_curves

    runs = find_runs(paths)
    target = out or (paths[0] / "curves.png" if len(paths) == 1 else Path("curves.png"))
    groups = {label: len(r) for label, r in group_runs(runs, by).items()}
    path = plot_curves(runs, target, by, x, window)
    if as_json:
        emit_json({"figure": str(path), "runs": len(runs), "groups": groups})
    else:
        listing = ", ".join(f"{k} ({v})" for k, v in groups.items())
        stderr.print(f"{len(runs)} run(s): {listing}\nfigure written to {path}", highlight=False)


def replay(
    run: Annotated[Optional[Path], typer.Argument(metavar="[RUN]", help="A training run folder: replay its best team x* (noise-free).")] = None,
    baseline: Annotated[Optional[str], typer.Option("--baseline", help=f"Scripted defenders instead of a run: {', '.join(SCRIPTED)}.")] = None,
    case: Case = None,
    preset: Preset = None,
    overrides: Set = None,
    episode: Annotated[int, typer.Option("--episode", metavar="K", help="Evaluation episode K (the same episode K as `mrpm evaluate` plays).")] = 0,
    seed: Seed = 0,
    out: FigureOut = None,
    gif: Annotated[bool, typer.Option("--gif", help="Also write an animation, the figure's name with .gif.")] = False,
    device: Device = "cpu",
    threads: Threads = None,
    as_json: Json = False,
) -> None:
    """Play one held-out evaluation episode with a run's best team or scripted defenders
    and draw it like the paper's Figs. 8-9: every path, interceptions, arrivals, damaged
    defenders. Default --out: RUN/replay-ep<K>.png, or runs/replay-<baseline>-<case>-ep<K>.png."""
    from .. import rng
    from ..figures import animate_episode, episode_trace, plot_episode
    from ..policies.scripted import make_scripted
    from ..runs.folder import runs_dir
    from ..runs.training import best_team_policy
    from ..scene import MRPE
    from ..scene.rollout import play

    if (run is None) == (baseline is None):
        raise ConfigError("give either a RUN folder or --baseline NAME")
    if not 0 <= episode < 1 << 32:
        raise ConfigError(f"--episode must be in 0..{(1 << 32) - 1}, not {episode}")
    suffix = f"-ep{episode}" + (f"-s{seed}" if seed else "")
    if run is not None:
        if case is not None or preset is not None:
            raise ConfigError("a RUN is replayed in its own scene: --case and --preset do "
                              "not apply (use --set to change a field)")
        if not run.is_dir():
            raise ConfigError(f"{run} does not exist")
        dev = setup_compute(device, threads or 1)
        cfg, policy = best_team_policy(run, dev, overrides or ())
        name, target = run.name, out or run / f"replay{suffix}.png"
    else:
        if baseline not in SCRIPTED:
            raise ConfigError(f"unknown baseline '{baseline}' (known: {', '.join(SCRIPTED)})")
        cfg = load_config(preset, case, overrides)
        dev = setup_compute(device, threads or 1)
        policy = make_scripted(baseline, cfg.scene)
        name = baseline
        target = out or runs_dir() / f"replay-{baseline}-{cfg.scene.case}{suffix}.png"
    env = MRPE(cfg.scene, dev)
    results = play(env, policy, rng.eval_seeds(seed, episode, 1, dev), cfg.reward, record=True)
    trace = episode_trace(results)
    title = f"{name} on {cfg.scene.case}, evaluation episode {episode} (seed {seed})"
    figure = plot_episode(trace, cfg.scene, target, title)
    animation = (animate_episode(trace, cfg.scene, target.with_suffix(".gif"), title)
                 if gif else None)
    if as_json:
        emit_json({"figure": str(figure), "gif": str(animation) if animation else None,
                   **trace.outcome()})
    else:
        stderr.print(f"{trace.caption().replace('$', '')}\nfigure written to {figure}"
                     + (f"\nanimation written to {animation}" if animation else ""),
                     highlight=False)
