"""The tables of a sweep (Table 4 style): one row per case and method or reward variant,
success rate as mean ± std over seeds plus the 95 % Wilson interval of all its episodes
pooled, and the mean outcomes."""

from __future__ import annotations

import csv
import io

import numpy as np

from ..evaluation import wilson_interval
from .grid import grid_label

LABELS = {"mrpm": "MRPM", "mrpm-we": "MRPM-we", "maddpg": "MADDPG", "de": "DE",
          "mappo": "MAPPO", "ippo": "IPPO", "dagger": "DAgger (plan)"}
COLUMNS = ("case", "row", "seeds", "sr_mean", "sr_std", "ci_low", "ci_high",
           "damaged_intruders", "surviving_defenders", "env_steps", "grad_updates",
           "train_minutes")


def row_label(job: dict, by: str) -> str:
    """``by='method'``: MRPM, MRPM-we, ... (scripted names as they are); ``'variant'``:
    MRPM-full, MRPM-u, ..."""
    name = LABELS.get(job["method"], job["method"])
    return f"{name}-{job['variant']}" if by == "variant" and job["method"] in LABELS else name


def row_key(job: dict, by: str) -> tuple[str, str]:
    """A job's table row: its ``row_label`` and its grid point's label ("" without one)."""
    return row_label(job, by), grid_label(tuple(job.get("grid") or ()))


def table_rows(results: list[dict], by: str, order: list[tuple[str, str]]) -> list[dict]:
    """Aggregate finished job results into rows, cases in order of appearance and rows in
    ``order`` (``row_key``s, the labels as the user listed them). A row has a ``grid``
    entry when some row has a grid point."""
    groups: dict[tuple[str, tuple[str, str]], list[dict]] = {}
    for r in results:
        groups.setdefault((r["job"]["case"], row_key(r["job"], by)), []).append(r)
    cases = list(dict.fromkeys(r["job"]["case"] for r in results))
    with_grid = any(g for _, g in order)
    rows = []
    for case in cases:
        for label, grid in order:
            group = groups.get((case, (label, grid)))
            if not group:
                continue
            ev = [r["eval"] for r in group]
            sr = np.array([e["success_rate"] for e in ev])
            wins, n = sum(e["successes"] for e in ev), sum(e["episodes"] for e in ev)
            low, high = wilson_interval(wins, n)
            train = [r.get("train") or {} for r in group]
            rows.append({
                "case": case, "row": label, **({"grid": grid} if with_grid else {}),
                "seeds": len(group),
                "sr_mean": float(sr.mean()), "sr_std": float(sr.std(ddof=1)) if len(sr) > 1 else 0.0,
                "ci_low": low, "ci_high": high,
                "damaged_intruders": float(np.mean([e["mean_damaged_intruders"] for e in ev])),
                "surviving_defenders": float(np.mean([e["mean_surviving_defenders"] for e in ev])),
                "env_steps": int(np.mean([t.get("env_steps", 0) for t in train])),
                "grad_updates": int(np.mean([t.get("grad_updates", 0) for t in train])),
                "train_minutes": float(np.mean([t.get("wall_time", 0.0) for t in train])) / 60,
            })
    return rows


def markdown(rows: list[dict], episodes: int) -> str:
    grid = any("grid" in r for r in rows)
    head = ("| case | method |" + (" grid |" if grid else "") + " seeds | SR mean ± std (%) | "
            "95 % CI, pooled (%) | damaged intruders | surviving defenders | env steps | "
            "grad updates | train min |\n" + "|---" * (10 + grid) + "|\n")
    body = "".join(
        f"| {r['case']} | {r['row']} |" + (f" {r['grid']} |" if grid else "") + f" {r['seeds']} | {100 * r['sr_mean']:.2f} ± "
        f"{100 * r['sr_std']:.2f} | {100 * r['ci_low']:.2f}-{100 * r['ci_high']:.2f} | "
        f"{r['damaged_intruders']:.3f} | {r['surviving_defenders']:.3f} | {r['env_steps']:,} | "
        f"{r['grad_updates']:,} | {r['train_minutes']:.1f} |\n" for r in rows)
    note = (f"\nEach run evaluated on {episodes:,} held-out episodes; a scripted defender is "
            f"evaluated once per case (it has no training seed).\n")
    return head + body + note


def csv_text(rows: list[dict]) -> str:
    columns = COLUMNS[:2] + ("grid",) + COLUMNS[2:] if any("grid" in r for r in rows) else COLUMNS
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()
