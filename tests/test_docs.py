"""The pages' tables that restate the code agree with it (mrpm_cli/docgen.py)."""

from dataclasses import replace
from pathlib import Path

from mrpm_cli import docgen

ROOT = Path(__file__).resolve().parent.parent


def test_options_and_metrics_tables_are_what_the_code_gives():
    for name, render in docgen.PAGES.items():
        page = (docgen.DOCS / name).read_text()
        assert render(page) == page, f"docs/{name} is stale: python -m mrpm_cli.docgen"


def test_the_options_table_fails_when_a_preset_value_changes(monkeypatch):
    page = (docgen.DOCS / "options.md").read_text()
    real = docgen.build_config

    def changed(name):
        cfg = real(name)
        return replace(cfg, maddpg=replace(cfg.maddpg, tau=0.07)) if name == "3v5" else cfg

    monkeypatch.setattr(docgen, "build_config", changed)
    new = docgen.options_page(page)
    diff = [(a, b) for a, b in zip(page.splitlines(), new.splitlines()) if a != b]
    assert diff == [(a, a.replace("| 0.05 | 0.05 |", "| 0.05 | 0.07 |")) for a, _ in diff]
    assert len(diff) == 1 and diff[0][0].startswith("| `tau` |")


def test_cell_values_by_hand():
    assert docgen.value_text(200.0) == "200" and docgen.value_text(500000) == "500,000"
    assert docgen.value_text([0.0, 0.3]) == "[0, 0.3]" and docgen.value_text(True) == "true"
    assert docgen._with_note("0", "0 (no cap)") == "0 (no cap)"
    assert docgen._with_note("5", "0 (no cap)") == "5"


def test_no_placeholder_in_the_pages():
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        assert "@@" not in page.read_text(), page
