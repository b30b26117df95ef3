"""Write results/table4.json from the Table 4 sweeps, and its tables into the docs.

    python results/table4.py

The tables go between the markers ``<!-- table4.py: NAME -->`` and ``<!-- /table4.py -->``
in docs/results.md (``methods``, ``ablation``, ``seeds``) and README.md (``readme``), so
the docs always show what table4.json holds; ``tests/test_results.py`` checks that they do.

The sweeps are ``results/compare-55min`` (methods) and ``results/ablate-2v3-210gen`` and
``results/ablate-3v5-150gen`` (MRPM's other reward variants; the full reward's runs are
the compare sweep's MRPM runs).
Each row: case, method, variant, seed (null for a scripted defender), run (the committed
folder, relative to the repository root), episodes, eval_seed, successes, success_rate,
ci_low, ci_high, train_minutes, env_steps and grad_updates. ``paper`` holds the paper's
Table 4 (SPEC §6). ``tests/test_results.py`` checks every row against its folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mrpm_cli.evaluation import wilson_interval

ROOT = Path(__file__).resolve().parent.parent
# The first sweep holding a row's (case, method, variant, seed) gives it: results/assign-tuned
# re-plays `assign` where its per-case defaults changed (presets/scripted/), before the
# compare sweep's evaluation with the old ones.
SWEEPS = ("results/ceiling", "results/assign-tuned", "results/compare-55min",
          "results/ablate-2v3-210gen", "results/ablate-3v5-150gen")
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
    """The table row a run belongs to: its method, or mrpm-VARIANT for another reward."""
    if row["method"] == "mrpm" and row["variant"] != "full":
        return f"mrpm-{row['variant']}"
    return row["method"]


def rows() -> list[dict]:
    out, seen = [], set()
    for sweep in SWEEPS:
        for result_file in sorted((ROOT / sweep).glob("runs/*/result.json")):
            r = json.loads(result_file.read_text())
            job, ev, train = r["job"], r["eval"], r.get("train")
            ident = (job["case"], job["method"], job["variant"], job["seed"] if train else None)
            if ident in seen:  # the ablation's full-reward runs are the compare sweep's
                continue
            seen.add(ident)
            out.append({
                "case": job["case"], "method": job["method"], "variant": job["variant"],
                "seed": ident[3], "run": str(result_file.parent.relative_to(ROOT)),
                "episodes": ev["episodes"], "eval_seed": ev["seed"],
                "successes": ev["successes"], "success_rate": ev["success_rate"],
                "ci_low": ev["ci_low"], "ci_high": ev["ci_high"],
                "train_minutes": round(train["wall_time"] / 60, 1) if train else None,
                "env_steps": train["env_steps"] if train else None,
                "grad_updates": train["grad_updates"] if train else None})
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


def methods_table(table: dict, short: bool = False, names: tuple[str, ...] = METHODS) -> str:
    """One row per method (or reward variant), ours beside the paper's per case; short: no
    intervals (README)."""
    cases = list(table["paper"])
    ours = "" if short else ", ours"
    out = "| method | " + " | ".join(f"{c}{ours} | {c}, paper" for c in cases) + " |\n"
    out += "|---|" + "---|---|" * len(cases) + "\n"
    for name in names:
        cells = []
        for case in cases:
            paper = table["paper"][case].get(name)
            cells += [summary(table["rows"], case, name, interval=not short),
                      "" if paper is None else f"{100 * paper:.2f} %"]
        if any(cells[::2]):
            out += f"| {LABELS[name]} | " + " | ".join(cells) + " |\n"
    return out


def seeds_table(table: dict) -> str:
    """Every learned run: its SR with its own interval, training minutes and counts."""
    out = ("| case | method | seed | SR (95 % CI) | train min | env steps | grad updates |\n"
           "|---|---|---|---|---|---|---|\n")
    for r in sorted((r for r in table["rows"] if r["seed"] is not None),
                    key=lambda r: (r["case"], ORDER.index(key(r)), r["seed"])):
        out += (f"| {r['case']} | {LABELS[key(r)]} | {r['seed']} | "
                f"{100 * r['success_rate']:.2f} % ({100 * r['ci_low']:.2f}-"
                f"{100 * r['ci_high']:.2f}) | {r['train_minutes']} | {r['env_steps']:,} | "
                f"{r['grad_updates']:,} |\n")
    return out


# Where each generated table goes: (file, marker name, the function that writes it)
BLOCKS = (("docs/results.md", "methods", methods_table),
          ("docs/results.md", "ablation", lambda table: methods_table(table, names=ABLATION)),
          ("docs/results.md", "seeds", seeds_table),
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
    table = {"rows": rows(), "paper": PAPER}
    (ROOT / "results" / "table4.json").write_text(json.dumps(table, indent=1) + "\n")
    write_docs(table)
    print(f"{len(table['rows'])} rows written to results/table4.json; tables in "
          + ", ".join(dict.fromkeys(f for f, _, _ in BLOCKS)))
    print(f"{job_hours():.1f} job-hours in the committed runs of results/ (training + evaluation)")


if __name__ == "__main__":
    main()
