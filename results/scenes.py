"""The plan-level teams in scenes they were not trained in (``results/scenes/``, made by
``results/scenes.sh``): rows for table4.json's ``scenes`` and the docs' tables.

Each evaluation is a folder ``results/scenes/POLICY-CASE-SCENE`` with its ``--json``
summary beside it (``POLICY-CASE-SCENE.json``) and its episodes' success bits
(``successes.npy``, written here from a local ``eval.h5``). POLICY: ``team2v3`` or
``team3v5`` (the learned team trained on that case) or a scripted baseline; SCENE: one of
``SCENES``. A row: policy, case, scene, folder, episodes, eval_seed, successes,
success_rate, ci_low, ci_high, and vs_assign, the paired test (McNemar) of a team against
``assign`` in the same case and scene on the same episodes (null for a baseline).
"""

from __future__ import annotations

import json
from pathlib import Path

from bits import success_bits, versus

ROOT = Path(__file__).resolve().parent.parent
FOLDER = ROOT / "results" / "scenes"
# SCENE: the --set fields of results/scenes.sh, and how the tables name it
SCENES = {"base": ("", "the preset's scene"),
          "random": ("scene.intruders=random", "random intruders"),
          "gain1": ("scene.evasion_gain=1", "evasion gain 1"),
          "gain3": ("scene.evasion_gain=3", "evasion gain 3")}
TEAMS = {"team2v3": "the 2v3 recipe's team (`2v3-plan-ppo`, seed 1)",
         "team3v5": "the 3v5 DAgger team (`3v5-plan` with `net.mate_times`, run P)"}
BASELINES = ("assign", "lookahead")


def parse(name: str) -> tuple[str, str, str]:
    """POLICY-CASE-SCENE -> (policy, case, scene)."""
    policy, case, scene = name.rsplit("-", 2)
    if scene not in SCENES or (policy not in TEAMS and policy not in BASELINES):
        raise SystemExit(f"scenes.py: {name} is not POLICY-CASE-SCENE")
    return policy, case, scene


def rows() -> list[dict]:
    out = []
    for summary in sorted(FOLDER.glob("*.json")):
        policy, case, scene = parse(summary.stem)
        r = json.loads(summary.read_text())
        out.append({"policy": policy, "case": case, "scene": scene,
                    "folder": str(summary.with_suffix("").relative_to(ROOT)),
                    **{k: r[k] for k in ("episodes", "successes", "success_rate", "ci_low",
                                         "ci_high")}, "eval_seed": r["seed"], "vs_assign": None})
    for row in out:
        assign = [a for a in out if a["policy"] == "assign" and (a["case"], a["scene"],
                  a["episodes"], a["eval_seed"]) == (row["case"], row["scene"], row["episodes"],
                                                     row["eval_seed"])]
        if row["policy"] in TEAMS and assign:
            row["vs_assign"] = versus(ROOT / row["folder"], ROOT / assign[0]["folder"],
                                      row["episodes"], ROOT)
        success_bits(ROOT / row["folder"], row["episodes"])  # committed for later pairings
    return out


def _sr(row: dict | None) -> str:
    if row is None:
        return ""
    return f"{100 * row['success_rate']:.2f} % ({100 * row['ci_low']:.2f}-{100 * row['ci_high']:.2f})"


def _versus(row: dict | None) -> str:
    v = row and row["vs_assign"]
    if not v:
        return ""
    return (f"{100 * v['difference']:+.2f} ({100 * v['ci_low']:+.2f}, {100 * v['ci_high']:+.2f}), "
            f"p = {v['p_value']:.2g}")


def _find(table: dict, policy: str, case: str, scene: str) -> dict | None:
    return next((r for r in table.get("scenes", ()) if (r["policy"], r["case"], r["scene"])
                 == (policy, case, scene)), None)


def robustness_table(table: dict) -> str:
    """Per case and scene: the case's learned team, `assign` and `lookahead`, and the
    team's paired difference from `assign`."""
    out = ("| case | scene | learned team | `assign` | `lookahead` | team − `assign` (95 % CI), "
           "McNemar p |\n|---|---|---|---|---|---|\n")
    found = False
    for case in ("2v3", "3v5"):
        for scene, (_, words) in SCENES.items():
            team = _find(table, f"team{case}", case, scene)
            cells = [team, _find(table, "assign", case, scene), _find(table, "lookahead", case, scene)]
            if any(cells):
                found = True
                out += (f"| {case} | {words} | " + " | ".join(_sr(c) for c in cells)
                        + f" | {_versus(team)} |\n")
    return out if found else "No evaluation in `results/scenes/` yet.\n"


def transfer_table(table: dict, team: str = "team3v5") -> str:
    """The entity-encoder team on every team size it was evaluated on, beside `assign`."""
    cases = sorted({r["case"] for r in table.get("scenes", ()) if r["policy"] == team
                    and r["scene"] == "base"}, key=lambda c: tuple(map(int, c.split("v"))))
    if not cases:
        return "No evaluation in `results/scenes/` yet.\n"
    out = "| case | learned team | `assign` | team − `assign` (95 % CI), McNemar p |\n|---|---|---|---|\n"
    for case in cases:
        row = _find(table, team, case, "base")
        assign = _find(table, "assign", case, "base")
        out += (f"| {case} | {_sr(row)} | {_sr(assign) or 'refuses this case'} | "
                f"{_versus(row)} |\n")
    return out
