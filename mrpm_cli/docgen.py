"""The pages' tables that restate values held in code, written from the code:

- ``docs/options.md``: in every table, the "code", "2v3", "3v5" and "paper" cells of each
  row, from the config defaults (``config.py``) and ``presets/{2v3,3v5,paper}.yaml`` (a
  preset cell is empty where the preset's value is the code's; a paper value that the
  paper preset marks "not in the paper" is "SPEC: v" or "— (v)"). The page keeps what
  only it holds: which keys share a row, the "measured" cells, the prose, the paper cells
  of keys that the paper preset leaves to the code, and a note in parentheses after a
  value, which stays while the value does.
- ``docs/learners.md``: the metrics.h5 columns of every learner, between the
  ``<!-- metrics columns -->`` and ``<!-- end of metrics columns -->`` lines.

    python -m mrpm_cli.docgen           # rewrite both pages
    python -m mrpm_cli.docgen --check   # exit 1 if either page is not what the code gives
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from .config import PRESETS_DIR, Config, build_config

DOCS = Path(__file__).resolve().parent.parent / "docs"
PRESET_COLUMNS = ("2v3", "3v5")
NOT_IN_PAPER = "not in the paper"
METRICS_BEGIN, METRICS_END = "<!-- metrics columns -->", "<!-- end of metrics columns -->"


def value_text(value) -> str:
    """A config value as the page writes it: 200.0 -> 200, 500000 -> 500,000, lists in
    brackets, booleans lower case."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, int):
        return f"{value:,}" if abs(value) >= 10_000 else str(value)
    return str(value)


def _values_text(values: list) -> str:
    """The values of a row's keys: one if they are all equal, else comma-separated."""
    texts = [value_text(v) for v in values]
    return texts[0] if len(set(texts)) == 1 else ", ".join(texts)


def _paper_marks(path: Path) -> dict[tuple[str, str], str]:
    """(section, key) -> comment, of the paper preset's values that its comments mark as
    not the paper's."""
    marks, section = {}, None
    for line in path.read_text().splitlines():
        top = re.match(r"^(\w+):", line)
        if top:
            section = top.group(1)
        entry = re.match(r"^\s+(\w+):[^#]*#(.*)$", line)
        if entry and section and NOT_IN_PAPER in entry.group(2):
            marks[section, entry.group(1)] = entry.group(2)
    return marks


def _with_note(new: str, old: str) -> str:
    """``new``, with the note of the page's ``old`` cell kept while its value is ``new``."""
    m = re.match(r"^(.*?) (\(.*\))$", old)
    return f"{new} {m.group(2)}" if m and m.group(1) == new else new


def options_page(page: str) -> str:
    """``page`` (docs/options.md) with its value cells written from the code."""
    code = Config().to_dict()
    presets = {name: build_config(name).to_dict() for name in PRESET_COLUMNS}
    paper_path = PRESETS_DIR / "paper.yaml"
    paper = build_config("paper").to_dict()
    import yaml

    paper_set = yaml.safe_load(paper_path.read_text())
    marks = _paper_marks(paper_path)
    out, section = [], None
    for line in page.splitlines():
        heading = re.match(r"^## (\w+)", line)
        if heading:
            section = heading.group(1)
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if section in code and line.startswith("| `") and len(cells) == 6:
            keys = re.findall(r"`(\w+)`", cells[0])
            try:
                values = [code[section][k] for k in keys]
            except KeyError as exc:
                raise ValueError(f"docs/options.md: {section}.{exc.args[0]} is no config key") from None
            row = [cells[0], _with_note(_values_text(values), cells[1])]
            for name in PRESET_COLUMNS:
                mine = [presets[name][section][k] for k in keys]
                row.append("" if mine == values else _values_text(mine))
            given = [k for k in keys if k in (paper_set.get(section) or {})]
            text = _values_text([paper[section][k] for k in keys])
            spec = [marks[section, k] for k in given if (section, k) in marks]
            if not given:  # the paper preset leaves it: the page says what the paper has
                text = cells[4]
            elif spec:
                text = f"SPEC: {text}" if "SPEC" in spec[0] else f"— ({text})"
            row += [_with_note(text, cells[4]), cells[5]]
            line = "|" + "|".join(f" {c} " if c else " " for c in row) + "|"
        out.append(line)
    return "\n".join(out) + "\n"


def metrics_table() -> str:
    """The metrics.h5 columns: the loop's, then the learners' (a column that learners
    describe differently lists each description with its methods)."""
    from .learners.methods import LEARNERS
    from .learners.trainer import CORE_COLUMNS

    described: dict[str, dict[str, list[str]]] = {}  # column -> description -> methods
    for method, cls in LEARNERS.items():
        for column, text in cls.columns.items():
            described.setdefault(column, {}).setdefault(text, []).append(method)
    lines = ["| column | methods | value |", "|---|---|---|"]
    lines += [f"| `{c}` | all | {text} |" for c, text in CORE_COLUMNS.items()]
    for column, texts in described.items():
        methods = ", ".join(m for ms in texts.values() for m in ms)
        text = next(iter(texts)) if len(texts) == 1 else "; ".join(
            f"{', '.join(ms)}: {t}" for t, ms in texts.items())
        lines.append(f"| `{column}` | {methods} | {text} |")
    return "\n".join(lines) + "\n"


def learners_page(page: str) -> str:
    """``page`` (docs/learners.md) with its metrics table written from the code."""
    begin, end = page.index(METRICS_BEGIN) + len(METRICS_BEGIN), page.index(METRICS_END)
    return page[:begin] + "\n" + metrics_table() + page[end:]


PAGES = {"options.md": options_page, "learners.md": learners_page}


def main(argv: list[str]) -> int:
    check = argv == ["--check"]
    stale = []
    for name, render in PAGES.items():
        path = DOCS / name
        page = path.read_text()
        new = render(page)
        if new != page:
            stale.append(name)
            if not check:
                path.write_text(new)
    if check and stale:
        print(f"stale: {', '.join(f'docs/{n}' for n in stale)} (python -m mrpm_cli.docgen)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
