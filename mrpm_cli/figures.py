"""Figures: learning curves of training runs (paper Figs. 4-7) and episode trajectories
(Figs. 8-9), drawn headless with matplotlib, imported only when a figure is drawn."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import names
from .config import START, ConfigError, SceneConfig
from .errors import echo
from .paths import atomic_write, check_path, check_writable

GROUP_BY = ("auto", "method", "variant", "run")
X_AXES = {"generation": "generation", "env_steps": "environment steps",
          "wall_time": "wall-clock minutes"}
# each panel: the first of its columns that a run has (the population's, else the gradient
# learner's episodes, else DAgger's), and its title
PANELS = ((("pop_reward_full", "pg_reward_full", "dagger_reward_full"), "(a) team reward $R_T$"),
          (("pop_fitness_max", "pg_fitness", "dagger_fitness"), "(b) best team fitness $F_T$"),
          (("test_success_rate",), "(c) test success rate"))
METHOD_LABELS = {"mrpm": "MRPM", "mrpm-we": "MRPM-we", "maddpg": "MADDPG", "de": "DE",
                 "mappo": "MAPPO", "ippo": "IPPO", "dagger": "DAgger (plan)"}
VARIANTS = names.VARIANTS


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_target(out: Path, what: str = "--out") -> Path:
    """``out`` as a figure file to write, checked before any work: a path the file system
    takes, not a folder, with a format matplotlib writes."""
    out = check_path(out, what)
    if out.is_dir():
        raise ConfigError(f"{what} {echo(out)} is a folder: give a file name, such as "
                          f"{echo(out / 'figure.png')}")
    fmt = out.suffix.lstrip(".").lower() or "png"
    from matplotlib.backend_bases import FigureCanvasBase

    if fmt not in FigureCanvasBase.get_supported_filetypes():
        raise ConfigError(f"cannot write a figure as '.{echo(fmt)}' (use .png, .pdf or .svg)")
    check_writable(out.parent, "figure's folder")
    return out


def _save(fig, out: Path, dpi: int = 120) -> Path:
    """Save ``fig`` to ``out`` through a temporary name in the same folder, then close it."""
    try:
        out = figure_target(out, "figure")
        fmt = out.suffix.lstrip(".").lower() or "png"
        with atomic_write(out, "the figure") as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
    finally:
        _pyplot().close(fig)
    return out


# ---------------------------------------------------------------------------- runs

def _is_run(path: Path) -> bool:
    return (path / "config.yaml").is_file() and (path / "metrics.h5").is_file()


def find_runs(paths) -> list[Path]:
    """Training run folders given directly or found anywhere below the given folders,
    sorted; ConfigError for a path that does not exist or holds no run."""
    found: set[Path] = set()
    for path in paths:
        path = check_path(path, "RUN_OR_SWEEP")
        if not path.exists():
            raise ConfigError(f"{echo(path)} does not exist")
        if not path.is_dir():
            raise ConfigError(f"{echo(path)} is a file, not a run or sweep folder")
        runs = {path} if _is_run(path) else {
            m.parent for m in path.rglob("metrics.h5") if _is_run(m.parent)
            and not (m.parent.name == START and _is_run(m.parent.parent))}  # a run's start
        if not runs:
            raise ConfigError(f"{echo(path)} holds no training run (no folder with config.yaml "
                              "and metrics.h5)")
        found |= runs
    return sorted(found)


def _read_metrics(run_dir: Path) -> tuple[dict, dict]:
    """A run's columns (today's names, ``runs/metrics.py``) and attributes; a run that
    trained its start first (``ppo.init_from preset:NAME``) has the start's rows first."""
    from .runs.metrics import read_metrics

    def read(path: Path) -> tuple[dict, dict]:
        try:
            return read_metrics(path)
        except OSError:
            raise ConfigError(f"{path} is corrupt or unreadable") from None

    cols, attrs = read(run_dir / "metrics.h5")
    if (run_dir / START / "metrics.h5").is_file():
        cols = _after(read(run_dir / START / "metrics.h5")[0], cols)
    missing = ["/".join(choices) for choices, _ in PANELS if not set(choices) & set(cols)] + (
        [] if "generation" in cols and "env_steps" in cols else ["generation/env_steps"])
    if missing:
        raise ConfigError(f"{run_dir}/metrics.h5 lacks {', '.join(missing)}")
    run_dir = Path(run_dir)
    in_sweep = run_dir.parent.name == "runs" and run_dir.parent.parent.name
    name = f"{run_dir.parent.parent.name}/{run_dir.name}" if in_sweep else run_dir.name
    return cols, attrs | {"run": name}


def _after(first: dict, then: dict) -> dict:
    """The rows of ``first`` and then of ``then`` (a column one lacks, or has in another
    shape, is NaN there), the generations of ``then`` counted on after ``first``'s."""
    n0, n1 = len(first["generation"]), len(then["generation"])

    def part(cols: dict, n: int, key: str, like: np.ndarray) -> np.ndarray:
        have = np.asarray(cols[key], float) if key in cols else None
        return have if have is not None and have.shape[1:] == like.shape[1:] else np.full(
            (n, *like.shape[1:]), np.nan)

    out = {}
    for key in dict.fromkeys([*then, *first]):
        like = np.asarray(then[key] if key in then else first[key])
        out[key] = np.concatenate([part(first, n0, key, like), part(then, n1, key, like)])
    out["generation"][n0:] += float(first["generation"][-1]) + 1 if n0 else 0.0
    return out


def run_label(attrs: dict, group_by: str, with_case: bool = False) -> str:
    """The curve label of one run: ``MRPM``, ``MRPM-ur``, ``2v3 MADDPG``, ..., or with
    ``group_by="run"`` its folder's name."""
    if group_by == "run":
        return str(attrs["run"])
    method = METHOD_LABELS.get(str(attrs.get("method")), str(attrs.get("method")))
    label = f"{method}-{attrs.get('variant')}" if group_by == "variant" else method
    label = f"{label} {attrs['grid']}" if attrs.get("grid") else label
    return f"{attrs.get('case')} {label}" if with_case else label


def _order(attrs: dict) -> tuple:
    """Paper order: case, then MRPM, MRPM-we, MADDPG, DE, then reward variants."""
    methods = list(METHOD_LABELS)
    method, variant = str(attrs.get("method")), str(attrs.get("variant"))
    return (str(attrs.get("case")), methods.index(method) if method in methods else len(methods),
            method, VARIANTS.index(variant) if variant in VARIANTS else len(VARIANTS), variant,
            attrs.get("grid_index", -1))


def group_runs(run_dirs, group_by: str = "auto", grids: dict | None = None
               ) -> dict[str, list[tuple[dict, dict]]]:
    """Runs' (columns, attrs) by curve label, in paper order; ``grids`` (a sweep's grid
    label per run folder) splits a label by grid point, in the order given."""
    if group_by not in GROUP_BY:
        raise ConfigError(f"unknown grouping '{group_by}' (use {', '.join(GROUP_BY)})")
    grids = {Path(k): v for k, v in (grids or {}).items()}
    order = list(dict.fromkeys(grids.values()))
    runs = []
    for r in run_dirs:
        cols, attrs = _read_metrics(Path(r))
        grid = grids.get(Path(r), "")
        runs.append((cols, attrs | ({"grid": grid, "grid_index": order.index(grid)} if grid else {})))
    if not runs:
        raise ConfigError("no runs to plot")

    def distinct(key: str) -> int:
        return len({str(a.get(key)) for _, a in runs})

    if group_by == "auto":
        group_by = "variant" if distinct("method") == 1 and distinct("variant") > 1 else "method"
    groups: dict[str, list] = {}
    for cols, attrs in sorted(runs, key=lambda r: _order(r[1])):
        label = run_label(attrs, group_by, distinct("case") > 1)
        groups.setdefault(label, []).append((cols, attrs))
    return groups


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing rolling mean over ``window`` rows (shorter at the start)."""
    if window <= 1 or len(y) < 2:
        return y
    c = np.concatenate([[0.0], np.cumsum(y)])
    hi = np.arange(1, len(y) + 1)
    lo = np.maximum(0, hi - window)
    return (c[hi] - c[lo]) / (hi - lo)


def _panel_values(cols: dict, choices: tuple[str, ...]) -> np.ndarray:
    """A run's values for a panel: its first column of ``choices``."""
    return np.asarray(next(cols[c] for c in choices if c in cols), dtype=float)


def _group_curve(runs, choices: tuple[str, ...], x: str, window: int | None):
    """x, mean and std of a panel's values (``choices``) over a group's runs; None when no
    row has a value. Against
    generations the runs are cut to the shortest; against env steps or wall time each run
    (its rows with a value) is interpolated onto the x range that every run covers, so a
    run that played fewer generations in the same minutes does not cut the others short."""
    if x == "generation":
        n = min(len(cols["generation"]) for cols, _ in runs)
        ys = np.stack([_panel_values(cols, choices)[:n] for cols, _ in runs])
        keep = np.isfinite(ys).any(0)
        if not keep.any():
            return None
        ys, xv = ys[:, keep], np.arange(1, n + 1, dtype=float)[keep]  # generations completed
    else:
        valued = []
        for cols, _ in runs:
            xr, yr = np.asarray(cols[x], dtype=float), _panel_values(cols, choices)
            has = np.isfinite(yr)
            if has.any():
                valued.append((xr[has], yr[has]))
        if not valued:
            return None
        lo, hi = max(xr[0] for xr, _ in valued), min(xr[-1] for xr, _ in valued)
        xv = np.linspace(lo, hi, max(len(xr) for xr, _ in valued)) if hi > lo else valued[0][0]
        ys = np.stack([np.interp(xv, xr, yr) for xr, yr in valued])
        xv = xv / 60 if x == "wall_time" else xv  # minutes
    with np.errstate(invalid="ignore"):
        mean, std = np.nanmean(ys, 0), np.nanstd(ys, 0)
    w = max(1, len(mean) // 50) if window is None else window
    return xv, smooth(mean, w), smooth(std, w), len(runs)


def plot_curves(run_dirs, out: Path, group_by: str = "auto", x: str = "generation",
                window: int | None = None, grids: dict | None = None) -> Path:
    """Learning curves of training runs: (a) R_T, (b) best F_T, (c) test success rate, one
    curve per group (mean over seeds, ±std band); ``window`` rows of trailing smoothing
    (default n_rows // 50, 1 = none). ``x``: one x axis, or several separated by commas
    (one row of panels each, e.g. ``generation,env_steps,wall_time``). ``grids``: a sweep's
    grid label per run folder, one curve per grid point. Writes ``out`` (PNG) and returns
    it."""
    xs = x.split(",")
    for one in xs:
        if one not in X_AXES:
            raise ConfigError(f"unknown x axis '{one}' (use {', '.join(X_AXES)})")
    groups = group_runs(run_dirs, group_by, grids)
    plt = _pyplot()

    fig, grid = plt.subplots(len(xs), 3, figsize=(15, 4.3 * len(xs)), squeeze=False)
    for row, one in zip(grid, xs):
        _panels(row, groups, one, window, plt)
    axes = grid[0]
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), frameon=False,
               bbox_to_anchor=(0.5, -0.01))
    cases = sorted({str(a.get("case")) for runs in groups.values() for _, a in runs})
    n_runs = sum(len(r) for r in groups.values())
    fig.suptitle(f"Learning curves, case{'s' if len(cases) > 1 else ''} {', '.join(cases)} "
                 f"({n_runs} run{'s' if n_runs > 1 else ''})")
    fig.tight_layout(rect=(0, 0.07 / len(xs), 1, 1))
    return _save(fig, out)


def _panels(axes, groups: dict, x: str, window: int | None, plt) -> None:
    """One row of the three panels against the x axis ``x``."""
    from matplotlib.ticker import MaxNLocator, PercentFormatter

    colours = plt.get_cmap("tab10")
    for i, (label, runs) in enumerate(groups.items()):
        for ax, (choices, _) in zip(axes, PANELS):
            curve = _group_curve(runs, choices, x, window)
            if curve is None:
                continue
            xv, mean, std, n = curve
            name = f"{label} (n={n})" if n > 1 else label
            marker = "o" if choices == ("test_success_rate",) and len(xv) <= 30 else None
            ax.plot(xv, mean, color=colours(i % 10), lw=1.6, marker=marker, ms=3.5, label=name)
            if n > 1:
                ax.fill_between(xv, mean - std, mean + std, color=colours(i % 10), alpha=0.25,
                                lw=0)
    for ax, (choices, title) in zip(axes, PANELS):
        ax.set_title(title)
        ax.set_xlabel(X_AXES[x])
        ax.grid(alpha=0.3)
        if x != "wall_time":
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if choices == ("test_success_rate",):
            ax.set_ylim(-0.02, 1.02)
            ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    axes[0].set_ylabel("mean over the generation's episodes")
    axes[1].set_ylabel("best of the population (MADDPG, MAPPO, IPPO: mean)")
    axes[2].set_ylabel("held-out test episodes")


# ---------------------------------------------------------------------------- episodes

@dataclass(frozen=True)
class EpisodeTrace:
    """One recorded episode, numpy arrays; agents are defenders first, then intruders."""

    pos: np.ndarray  # (K+1, N, 2)
    running: np.ndarray  # (K+1, N) bool
    arrived: np.ndarray  # (M,) bool, intruders that reached the region
    success: bool
    completion_time: float  # T_c, seconds

    @property
    def n_def(self) -> int:
        return self.pos.shape[1] - len(self.arrived)

    @property
    def end_index(self) -> np.ndarray:
        """(N,) the record index where each agent stopped running (the last one if never)."""
        stopped = ~self.running
        return np.where(stopped.any(0), stopped.argmax(0), len(self.running) - 1)

    @property
    def finished(self) -> np.ndarray:
        """(N,) bool: the agent stopped running (damaged, intercepted or arrived)."""
        return ~self.running[-1]

    @property
    def intercepted(self) -> np.ndarray:
        """(M,) bool: intruders damaged before reaching the region."""
        return self.finished[self.n_def:] & ~self.arrived

    @property
    def damaged_defenders(self) -> np.ndarray:
        return self.finished[: self.n_def]

    def outcome(self) -> dict:
        return {"success": bool(self.success), "intercepted": int(self.intercepted.sum()),
                "arrived": int(self.arrived.sum()),
                "completion_time": round(float(self.completion_time), 3)}

    def caption(self) -> str:
        o, m, nd = self.outcome(), len(self.arrived), self.n_def
        lost = int(self.damaged_defenders.sum())
        return (f"{'success' if o['success'] else 'failure'}: {o['intercepted']}/{m} "
                f"intercepted, {o['arrived']} arrived, {nd - lost}/{nd} defenders intact, "
                f"$T_c$ = {o['completion_time']:.1f} s")


def episode_trace(results, b: int = 0) -> EpisodeTrace:
    """Episode ``b`` of ``play(..., record=True)``'s EpisodeResults."""
    rec = results.record
    if rec is None:
        raise ValueError("the episode was played without record=True")
    return EpisodeTrace(pos=rec.pos[b].detach().cpu().numpy(),
                        running=rec.running[b].cpu().numpy(),
                        arrived=results.final_state.arrived[b].cpu().numpy(),
                        success=bool(results.success[b]),
                        completion_time=float(results.completion_time[b]))


def _colours(trace: EpisodeTrace) -> list:
    plt = _pyplot()
    nd, m = trace.n_def, len(trace.arrived)
    return ([plt.get_cmap("Blues")(v) for v in np.linspace(0.55, 0.95, nd)]
            + [plt.get_cmap("Reds")(v) for v in np.linspace(0.45, 0.9, m)])


def _arena(ax, scene_cfg: SceneConfig) -> None:
    from matplotlib.patches import Circle

    ax.add_patch(Circle(scene_cfg.center, scene_cfg.region_radius, facecolor="#c9e7c4",
                        edgecolor="#3a8a3a", lw=1.2, zorder=0))
    ax.set_xlim(0, scene_cfg.arena)
    ax.set_ylim(0, scene_cfg.arena)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.2)


# Event markers: (marker, size, face, edge, legend label)
_EVENTS = {"intercepted": ("X", 110, "black", "white", "intruder intercepted"),
           "arrived": ("*", 260, "red", "black", "intruder arrived in region"),
           "damaged": ("X", 110, "0.55", "black", "defender damaged")}


def _event(trace: EpisodeTrace, i: int) -> str | None:
    nd = trace.n_def
    if not trace.finished[i]:
        return None
    if i < nd:
        return "damaged"
    return "arrived" if trace.arrived[i - nd] else "intercepted"


def _legend(ax, traces: list[EpisodeTrace]) -> None:
    """One legend, right of ``ax``, for the markers that occur in any of ``traces``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    colours = _colours(traces[0])
    nd = traces[0].n_def
    handles = [Line2D([], [], color=colours[0], lw=2, label="defender path"),
               Line2D([], [], color=colours[-1], lw=2, label="intruder path"),
               Line2D([], [], ls="", marker="o", mfc="white", mec="0.2", label="start"),
               Patch(facecolor="#c9e7c4", edgecolor="#3a8a3a", label="protected region")]
    present = {_event(t, i) for t in traces for i in range(len(colours))} - {None}
    handles += [Line2D([], [], ls="", marker=mk, ms=np.sqrt(s), mfc=fc, mec=ec, label=lab)
                for key, (mk, s, fc, ec, lab) in _EVENTS.items() if key in present]
    if any(not t.finished[:nd].all() for t in traces):
        handles.append(Line2D([], [], ls="", marker="o", ms=6, mfc=colours[0], mec="black",
                              label="defender at the end"))
    if any(not t.finished[nd:].all() for t in traces):
        handles.append(Line2D([], [], ls="", marker="o", ms=6, mfc=colours[-1], mec="black",
                              label="intruder at the time limit"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
              fontsize=9)


def _draw_episode(ax, trace: EpisodeTrace, scene_cfg: SceneConfig) -> None:
    """Every agent's path on ``ax``, from its start marker to how it ended."""
    from matplotlib.patheffects import withStroke

    _arena(ax, scene_cfg)
    colours, ends, nd = _colours(trace), trace.end_index, trace.n_def
    for i, colour in enumerate(colours):
        path = trace.pos[: ends[i] + 1, i]
        ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.5, zorder=2)
        ax.scatter(*path[0], s=45, facecolor="white", edgecolor=colour, lw=1.8, zorder=3)
        ax.annotate(f"D{i + 1}" if i < nd else f"I{i - nd + 1}", path[0], xytext=(4, 4),
                    textcoords="offset points", fontsize=8, color=colour, fontweight="bold",
                    path_effects=[withStroke(linewidth=2.5, foreground="white")], zorder=5)
        event = _event(trace, i)
        if event:
            mk, s, fc, ec, _ = _EVENTS[event]
            ax.scatter(*path[-1], marker=mk, s=s, facecolor=fc, edgecolor=ec, lw=0.8, zorder=4)
        else:
            ax.scatter(*path[-1], s=30, facecolor=colour, edgecolor="black", lw=0.6, zorder=4)


def plot_episode(trace: EpisodeTrace, scene_cfg: SceneConfig, out: Path, title: str = "") -> Path:
    """Trajectories of one episode (paper Figs. 8-9): the region, every agent's path from
    its start marker to how it ended; the caption gives the outcome. Writes ``out``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.6, 5.8))
    _draw_episode(ax, trace, scene_cfg)
    _legend(ax, [trace])
    ax.set_title("\n".join(t for t in (title, trace.caption()) if t), fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


def plot_episodes(traces: list[EpisodeTrace], names: list[str], scene_cfg: SceneConfig,
                  out: Path, title: str = "", columns: int = 3) -> Path:
    """The same episode played by several teams, one panel each (like the paper's Figs.
    8-9, one panel per method), under one legend; each panel's title gives its outcome."""
    plt = _pyplot()
    n = len(traces)
    cols = min(n, columns)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.3 * cols + 2.2, 4.5 * rows), squeeze=False)
    for ax, trace, name in zip(axes.flat, traces, names):
        _draw_episode(ax, trace, scene_cfg)
        ax.set_title(f"{name}\n{trace.caption()}", fontsize=8.5)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    _legend(axes[0, cols - 1], traces)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, out)


def animate_episode(trace: EpisodeTrace, scene_cfg: SceneConfig, out: Path, title: str = "",
                    frames: int = 80, fps: int = 12) -> Path:
    """The episode as a GIF of about ``frames`` frames (subsampled steps, the last one held
    for a second). The static figure is drawn once and the moving artists blitted on it
    (a full redraw per frame, as animation.PillowWriter does, is ~10x slower)."""
    plt = _pyplot()
    from PIL import Image

    fig, ax = plt.subplots(figsize=(6.4, 5.0), dpi=80)
    _arena(ax, scene_cfg)
    colours, ends = _colours(trace), trace.end_index
    moving = []
    for i, c in enumerate(colours):
        ax.scatter(*trace.pos[0, i], s=35, facecolor="white", edgecolor=c, lw=1.5, zorder=3)
        line = ax.plot([], [], color=c, lw=1.4, animated=True)[0]
        head = ax.plot([], [], ls="", marker="o", ms=6, mfc=c, mec="black", mew=0.6,
                       animated=True)[0]
        mk, s, fc, ec, _ = _EVENTS.get(_event(trace, i) or "", ("o", 1, "none", "none", ""))
        mark = ax.scatter(*trace.pos[ends[i], i], marker=mk, s=s, facecolor=fc, edgecolor=ec,
                          lw=0.8, zorder=4, animated=True)
        moving.append((line, head, mark))
    _legend(ax, [trace])
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9,
                    animated=True)
    ax.set_title("\n".join(t for t in (title, trace.caption()) if t), fontsize=9)
    fig.tight_layout()
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    n = len(trace.pos)
    images = []
    for k in np.unique(np.linspace(0, n - 1, min(frames, n)).round().astype(int)):
        canvas.restore_region(background)
        for i, (line, head, mark) in enumerate(moving):
            j = min(k, ends[i])
            line.set_data(trace.pos[: j + 1, i, 0], trace.pos[: j + 1, i, 1])
            head.set_data([trace.pos[j, i, 0]], [trace.pos[j, i, 1]])
            done = k >= ends[i] and _event(trace, i) is not None
            ax.draw_artist(line)
            ax.draw_artist(mark if done else head)
        clock.set_text(f"t = {k * scene_cfg.dt:.1f} s")
        ax.draw_artist(clock)
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy()))
    plt.close(fig)
    palette = images[-1].quantize(128, method=Image.Quantize.MEDIANCUT)  # one palette, fast
    images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    out = Path(out)
    durations = [int(1000 / fps)] * (len(images) - 1) + [1500]  # hold the end
    with atomic_write(out, "the animation") as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=durations, loop=0)
    return out
