"""`mrpm validate-intruders`: the paper's Fig. 3 experiment."""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from ..config import Config, with_eval
from ..evaluation import evaluate_policy
from ..policies.scripted import make_scripted
from .options import Case, Device, Json, Preset, Quiet, Seed, Set, Threads, emit_json, load_config, setup_compute

DEFENDERS = ("static", "drift")
INTRUDERS = ("proposed", "random")


def validate_intruders(
    case: Case = "3v3",
    preset: Preset = None,
    overrides: Set = None,
    episodes: Annotated[int, typer.Option("--episodes", "-n", min=1, help="Episodes per pairing.")] = 2000,
    seed: Seed = 0,
    device: Device = "cpu",
    threads: Threads = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Fig. 3: against defenders that stand still (static) or drift toward the nearest
    intruder with a_max = v_max = 1 (drift), how often do all intruders reach the region,
    with the proposed strategy (Eq. 2) and with random accelerations?"""
    # --episodes and --seed are checked as eval.episodes and eval.seed
    cfg = with_eval(load_config(preset, case, overrides), episodes, seed)
    dev = setup_compute(device, threads)
    rows = [validate_pair(cfg, d, i, episodes, seed, dev, quiet)
            for d in DEFENDERS for i in INTRUDERS]
    if as_json:
        emit_json(rows)
        return
    table = Table(title=f"Intruder validation on {cfg.scene.case}, {episodes} episodes each")
    for col in ("defenders", "intruders", "all arrived", "mean arrived", "mean time all arrived"):
        table.add_column(col)
    for r in rows:
        t = r["mean_time_all_arrived"]
        table.add_row(r["defenders"], r["intruders"], f"{r['all_arrived_rate']:.2%}",
                      f"{r['mean_arrived']:.3f} / {cfg.scene.n_int}",
                      "-" if t is None else f"{t:.2f} s")
    Console().print(table)


def validate_pair(cfg: Config, defenders: str, intruders: str, episodes: int, seed: int,
                  device, quiet: bool) -> dict:
    cfg = replace(cfg, scene=replace(cfg.scene, intruders=intruders))
    _, cols = evaluate_policy(cfg, lambda env: make_scripted(defenders, cfg.scene), episodes,
                              seed, device, quiet, label=f"{defenders} vs {intruders}")
    all_in = cols["arrived_intruders"] == cfg.scene.n_int
    times = cols["completion_time"][all_in]
    return {"defenders": defenders, "intruders": intruders,
            "all_arrived_rate": float(all_in.mean()),
            "mean_arrived": float(cols["arrived_intruders"].mean()),
            "mean_time_all_arrived": float(times.mean()) if len(times) else None}
