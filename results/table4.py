"""Write results/table4.json: one row per committed run folder with a held-out evaluation
(``results/*/runs/*/result.json``), paths relative to the repository root.

    python results/table4.py

Each row: case, method, variant, seed, run (the folder), episodes, eval_seed, successes,
success_rate, ci_low, ci_high, train_minutes, env_steps, grad_updates, and design (the
learner recipe, read from the run's config.yaml: encoder, batch, x_PG episodes, K).
``paper`` holds the paper's Table 4 (SPEC §6). ``tests/test_results.py`` checks every row
against its folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
PAPER = {"2v3": {"mrpm": 0.9702, "mrpm-we": 0.6831, "maddpg": 0.4336, "de": 0.0,
                 "mrpm-ur": 0.6074, "mrpm-uc": 0.1365, "mrpm-u": 0.0},
         "3v5": {"mrpm": 0.9127, "mrpm-we": 0.7226, "maddpg": 0.4049, "de": 0.0,
                 "mrpm-ur": 0.0321, "mrpm-uc": 0.0040, "mrpm-u": 0.0}}


def design(run: Path) -> str | None:
    """The learner recipe of a learned run, from its config.yaml."""
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    if "train" not in cfg or cfg["train"].get("method") == "de":
        return None
    m, net, t = cfg["maddpg"], cfg["net"], cfg["train"]
    return (f"{net.get('encoder', 'mlp')} encoder, batch {m['batch_size']}, "
            f"{m['updates_per_generation']} updates and {m['episodes_per_generation']} x_PG "
            f"episodes per generation, K {t['episodes_per_team']}")


def rows() -> list[dict]:
    out = []
    for result_file in sorted(ROOT.glob("results/*/runs/*/result.json")):
        run = result_file.parent
        r = json.loads(result_file.read_text())
        job, ev, train = r["job"], r["eval"], r.get("train")
        out.append({
            "case": job["case"], "method": job["method"], "variant": job["variant"],
            "seed": job["seed"] if train else None, "run": str(run.relative_to(ROOT)),
            "episodes": ev["episodes"], "eval_seed": ev["seed"], "successes": ev["successes"],
            "success_rate": ev["success_rate"], "ci_low": ev["ci_low"], "ci_high": ev["ci_high"],
            "train_minutes": round(train["wall_time"] / 60, 1) if train else None,
            "env_steps": train["env_steps"] if train else None,
            "grad_updates": train["grad_updates"] if train else None,
            "design": design(run) if train else None})
    return out


def main() -> None:
    table = {"rows": rows(), "paper": PAPER}
    (ROOT / "results" / "table4.json").write_text(json.dumps(table, indent=1) + "\n")
    print(f"{len(table['rows'])} rows written to results/table4.json")


if __name__ == "__main__":
    main()
