"""Write results/table4.json from the Table 4 sweeps, and its tables into the docs.

    python results/table4.py

The tables go between the markers ``<!-- table4.py: NAME -->`` and ``<!-- /table4.py -->``
in docs/results.md (``methods``, ``ablation``, ``seeds``) and README.md (``readme``), so
the docs always show what table4.json holds; ``tests/test_results.py`` checks that they do.

The sweeps are ``results/compare-55min`` (methods) and ``results/ablate-2v3-210gen`` and
``results/ablate-3v5-150gen`` (MRPM's other reward variants; the full reward's runs are
the compare sweep's MRPM runs), and the recipes beyond the presets of Table 4, each in a
sweep of its own with ``assign`` on the same episodes (``RECIPES``).
Each row: case, method, variant, seed (null for a scripted defender), preset (the recipe
it was trained with; null: the case's own), run (the committed folder, relative to the
repository root), episodes, eval_seed, successes, success_rate, ci_low, ci_high,
train_minutes, env_steps, grad_updates, and vs_assign: the paired test (McNemar) against
the sweep's ``assign`` on the same episodes, from both folders' ``successes.npy`` (the
episodes' success bits, ``np.packbits``; written here from a local ``eval.h5``), or null.
``paper`` holds the paper's Table 4 (SPEC §6); ``scenes`` the learned teams in other
scenes and on other team sizes (``results/scenes.py``). ``tests/test_results.py`` checks
every row against its folder.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import yaml

from mrpm_cli.evaluation import wilson_interval

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bits  # noqa: E402  (results/bits.py and results/scenes.py, beside this file)
import scenes  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
# The first sweep holding a row's (case, method, variant, seed) gives it: results/assign-tuned
# re-plays `assign` where its per-case defaults changed (presets/scripted/), before the
# compare sweep's evaluation with the old ones.
SWEEPS = ("results/ceiling", "results/assign-tuned", "results/compare-55min",
          "results/ablate-2v3-210gen", "results/ablate-3v5-150gen",
          "results/curriculum-3v5", "results/plan-2v3")
# Recipes: presets beyond the cases' own, whose rows stand apart from the methods trained
# with those (a row's key is METHOD@PRESET), with how the tables name them
RECIPES = {"3v5-curriculum": "curriculum 1v1 → 1v2 → 2v3 → 3v5",
           "2v3-plan-ppo": "plan-level, DAgger then MAPPO"}
PAPER = {"2v3": {"mrpm": 0.9702, "mrpm-we": 0.6831, "maddpg": 0.4336, "de": 0.0,
                 "mrpm-ur": 0.6074, "mrpm-uc": 0.1365, "mrpm-u": 0.0},
         "3v5": {"mrpm": 0.9127, "mrpm-we": 0.7226, "maddpg": 0.4049, "de": 0.0,
                 "mrpm-ur": 0.0321, "mrpm-uc": 0.0040, "mrpm-u": 0.0}}
# Table rows: a learner's name, or MRPM with a reward variant (the ablation)
METHODS = ("mrpm", "mrpm-we", "maddpg", "de", "mappo", "ippo", "assign", "greedy", "lookahead")
ABLATION = ("mrpm", "mrpm-ur", "mrpm-uc", "mrpm-u")
ORDER = METHODS[:6] + ABLATION[1:] + METHODS[6:]
LABELS = {"mrpm": "MRPM", "mrpm-we": "MRPM-we", "maddpg": "MADDPG", "de": "DE",
          "mappo": "MAPPO", "ippo": "IPPO", "mrpm-ur": "MRPM-ur", "mrpm-uc": "MRPM-uc",
          "mrpm-u": "MRPM-u", "assign": "`assign` (scripted)", "greedy": "`greedy` (scripted)",
          "lookahead": "`lookahead` (ceiling: simulates the future)"}


def key(row: dict) -> str:
    """The table row a run belongs to: its method, or mrpm-VARIANT for another reward;
    METHOD@PRESET for a recipe's run."""
    if row["method"] == "mrpm" and row["variant"] != "full":
        name = f"mrpm-{row['variant']}"
    else:
        name = row["method"]
    return f"{name}@{row['preset']}" if row.get("preset") in RECIPES else name


def label(name: str) -> str:
    method, _, preset = name.partition("@")
    return f"{LABELS[method]}, {RECIPES[preset]} (`{preset}`)" if preset else LABELS[name]


def order(name: str) -> tuple:
    """The methods in ORDER, then the recipes' rows, by method and preset."""
    method, _, preset = name.partition("@")
    return (bool(preset), ORDER.index(method), preset)


def _episodes(run: Path) -> int:
    return json.loads((run / "result.json").read_text())["eval"]["episodes"]


def versus(run: Path, other: Path) -> dict | None:
    """The paired test of ``run`` against ``other`` on the same episodes, or None."""
    return bits.versus(run, other, _episodes(run), ROOT)


def rows() -> list[dict]:
    out, seen = [], set()
    for sweep in SWEEPS:
        results = {f.parent: json.loads(f.read_text())
                   for f in sorted((ROOT / sweep).glob("runs/*/result.json"))}
        for run, r in results.items():
            job, ev, train = r["job"], r["eval"], r.get("train")
            preset = job.get("preset") if job.get("preset") in RECIPES else None
            ident = (job["case"], job["method"], job["variant"], job["seed"] if train else None,
                     preset)
            if ident in seen:  # the ablation's full-reward runs are the compare sweep's
                continue
            seen.add(ident)
            assign = [a for a, ra in results.items() if ra["job"]["method"] == "assign"
                      and ra["job"]["case"] == job["case"] and ra["eval"]["seed"] == ev["seed"]
                      and ra["eval"]["episodes"] == ev["episodes"]]
            out.append({
                "case": job["case"], "method": job["method"], "variant": job["variant"],
                "seed": ident[3], "preset": preset, "run": str(run.relative_to(ROOT)),
                "episodes": ev["episodes"], "eval_seed": ev["seed"],
                "successes": ev["successes"], "success_rate": ev["success_rate"],
                "ci_low": ev["ci_low"], "ci_high": ev["ci_high"],
                "train_minutes": round(train["wall_time"] / 60, 1) if train else None,
                "env_steps": train["env_steps"] if train else None,
                "grad_updates": train["grad_updates"] if train else None,
                "vs_assign": versus(run, assign[0]) if train and preset and assign else None})
            if preset:
                bits.success_bits(run, _episodes(run))  # committed: a later assign pairs with it
    return out


def summary(table_rows: list[dict], case: str, name: str, interval: bool = True) -> str:
    """'mean ± std % (pooled 95 % CI, seeds if not 3)' over the seeds of one table cell,
    '' if none; interval False leaves the CI out."""
    group = [r for r in table_rows if r["case"] == case and key(r) == name]
    if not group:
        return ""
    sr = 100 * np.array([r["success_rate"] for r in group])
    low, high = wilson_interval(sum(r["successes"] for r in group),
                                sum(r["episodes"] for r in group))
    notes = [f"{100 * low:.2f}-{100 * high:.2f}"] if interval else []
    if group[0]["seed"] is None:  # scripted: one evaluation
        mean = f"{sr[0]:.2f} %"
    else:
        mean = f"{sr.mean():.2f}" + (f" ± {sr.std(ddof=1):.2f}" if len(sr) > 1 else "") + " %"
        if len(sr) != 3:
            notes.append(f"{len(sr)} seed{'s' * (len(sr) > 1)}")
    return mean + (f" ({', '.join(notes)})" if notes else "")


def recipe_names(table: dict) -> tuple[str, ...]:
    return tuple(sorted({key(r) for r in table["rows"] if r["preset"] and r["seed"] is not None},
                        key=order))


def methods_table(table: dict, short: bool = False, names: tuple[str, ...] | None = None) -> str:
    """One row per method (or reward variant; default: the methods, then the recipes'
    learned rows), ours beside the paper's per case; short: no intervals (README)."""
    names = METHODS + recipe_names(table) if names is None else names
    cases = list(table["paper"])
    ours = "" if short else ", ours"
    out = "| method | " + " | ".join(f"{c}{ours} | {c}, paper" for c in cases) + " |\n"
    out += "|---|" + "---|---|" * len(cases) + "\n"
    for name in names:
        cells = []
        for case in cases:
            paper = None if "@" in name else table["paper"][case].get(name)
            cells += [summary(table["rows"], case, name, interval=not short),
                      "" if paper is None else f"{100 * paper:.2f} %"]
        if any(cells[::2]):
            out += f"| {label(name)} | " + " | ".join(cells) + " |\n"
    return out


def seeds_table(table: dict) -> str:
    """Every learned run: its SR with its own interval, training minutes and counts."""
    out = ("| case | method | seed | SR (95 % CI) | train min | env steps | grad updates |\n"
           "|---|---|---|---|---|---|---|\n")
    for r in sorted((r for r in table["rows"] if r["seed"] is not None),
                    key=lambda r: (r["case"], order(key(r)), r["seed"])):
        out += (f"| {r['case']} | {label(key(r))} | {r['seed']} | "
                f"{100 * r['success_rate']:.2f} % ({100 * r['ci_low']:.2f}-"
                f"{100 * r['ci_high']:.2f}) | {r['train_minutes']} | {r['env_steps']:,} | "
                f"{r['grad_updates']:,} |\n")
    return out


def paired_table(table: dict) -> str:
    """Every recipe run against `assign` on the same episodes: the paired SR difference
    with its 95 % interval, the episodes each wins alone, and McNemar's p."""
    paired = sorted((r for r in table["rows"] if r["vs_assign"]),
                    key=lambda r: (r["case"], order(key(r)), r["seed"]))
    if not paired:
        return "No recipe run is paired with `assign` yet.\n"
    out = ("| case | recipe | seed | SR (95 % CI) | `assign` on the same | difference (95 % CI) "
           "| won alone: run / `assign` | p |\n|---|---|---|---|---|---|---|---|\n")
    for r in paired:
        v = r["vs_assign"]
        assign = next(a for a in table["rows"] if a["run"] == v["against"])
        out += (f"| {r['case']} | {label(key(r))} | {r['seed']} | "
                f"{100 * r['success_rate']:.2f} % ({100 * r['ci_low']:.2f}-{100 * r['ci_high']:.2f}) | "
                f"{100 * assign['success_rate']:.2f} % | {100 * v['difference']:+.2f} "
                f"({100 * v['ci_low']:+.2f}, {100 * v['ci_high']:+.2f}) | "
                f"{v['a_only']:,} / {v['b_only']:,} | {v['p_value']:.2g} |\n")
    return out


def minutes_table(table: dict, preset: str = "3v5-curriculum", marks=(30, 60, 120)) -> str:
    """The curriculum runs at 30, 60 and 120 minutes of recorded training time: the stage
    they were in, their env steps, and their last test SR there (100 test episodes of that
    stage's case), from each run's metrics.h5."""
    from mrpm_cli.runs.metrics import read_metrics

    runs = sorted((r for r in table["rows"] if r["preset"] == preset and r["seed"] is not None),
                  key=lambda r: (order(key(r)), r["seed"]))
    if not runs:
        return f"No `{preset}` run has finished yet.\n"
    head = " | ".join(f"{m} min: stage, env steps, test SR" for m in marks)
    out = f"| method | seed | {head} | held-out SR at the end |\n|---|---|" + "---|" * len(marks) + "---|\n"
    for r in runs:
        cols, attrs = read_metrics(ROOT / r["run"] / "metrics.h5")
        cfg_stages = [st["case"] for st in yaml.safe_load(attrs["config"])["train"]["curriculum"]]
        cells = []
        for m in marks:
            before = np.nonzero(cols["wall_time"] <= 60 * m)[0]
            if not len(before):
                cells.append("")
                continue
            i = before[-1]
            stage = int(cols["stage"][i])
            tested = before[np.isfinite(cols["test_success_rate"][before])
                            & (cols["stage"][before] == stage)]
            sr = f"{100 * cols['test_success_rate'][tested[-1]]:.0f} %" if len(tested) else "—"
            cells.append(f"{cfg_stages[stage]}, {cols['env_steps'][i] / 1e6:.1f} M, {sr}")
        out += (f"| {label(key(r)).split(',')[0]} | {r['seed']} | " + " | ".join(cells)
                + f" | {100 * r['success_rate']:.2f} % |\n")
    return out


# Where each generated table goes: (file, marker name, the function that writes it)
BLOCKS = (("docs/results.md", "methods", methods_table),
          ("docs/results.md", "ablation", lambda table: methods_table(table, names=ABLATION)),
          ("docs/results.md", "seeds", seeds_table),
          ("docs/results.md", "paired", paired_table),
          ("docs/results.md", "curriculum", minutes_table),
          ("docs/results.md", "robustness", scenes.robustness_table),
          ("docs/results.md", "transfer", scenes.transfer_table),
          ("README.md", "readme", lambda table: methods_table(table, short=True)))
END = "<!-- /table4.py -->"


def splice(text: str, name: str, block: str) -> str:
    """text with the lines between marker NAME and the next END replaced by block."""
    start = f"<!-- table4.py: {name} -->"
    head, found, rest = text.partition(start + "\n")
    if not found or END not in rest:
        raise SystemExit(f"table4.py: no '{start}' ... '{END}' block to fill")
    return head + start + "\n" + block + rest[rest.index(END):]


def block(text: str, name: str) -> str:
    """The lines between marker NAME and the next END (what splice replaces)."""
    rest = text.partition(f"<!-- table4.py: {name} -->\n")[2]
    return rest[:rest.index(END)] if END in rest else ""


def write_docs(table: dict) -> None:
    for file, name, write in BLOCKS:
        path = ROOT / file
        path.write_text(splice(path.read_text(), name, write(table)))


def job_hours() -> float:
    """The compute of every committed run in results/: training plus evaluation, in
    hours of one core (each job ran on one torch thread)."""
    seconds = 0.0
    for result_file in (ROOT / "results").glob("*/runs/*/result.json"):
        r = json.loads(result_file.read_text())
        seconds += (r.get("train") or {}).get("wall_time", 0.0) + r["eval"]["seconds"]
    return seconds / 3600


def main() -> None:
    table = {"rows": rows(), "scenes": scenes.rows(), "paper": PAPER}
    (ROOT / "results" / "table4.json").write_text(json.dumps(table, indent=1) + "\n")
    write_docs(table)
    print(f"{len(table['rows'])} rows written to results/table4.json; tables in "
          + ", ".join(dict.fromkeys(f for f, _, _ in BLOCKS)))
    print(f"{job_hours():.1f} job-hours in the committed runs of results/ (training + evaluation)")


if __name__ == "__main__":
    main()
