"""The name registry (mrpm_cli/names.py) and the package's import graph."""

import ast
from pathlib import Path

from mrpm_cli import names

PACKAGE = Path(__file__).resolve().parent.parent / "mrpm_cli"


def test_registry_matches_the_implementations():
    from mrpm_cli import figures, rewards
    from mrpm_cli.cli.train import Method, Variant
    from mrpm_cli.learners.methods import LEARNERS
    from mrpm_cli.policies.scripted import SCRIPTED

    assert tuple(SCRIPTED) == names.SCRIPTED
    assert tuple(rewards.VARIANTS) == names.VARIANTS == figures.VARIANTS
    assert tuple(v.value for v in Variant) == names.VARIANTS
    assert tuple(m.value for m in Method) == names.METHODS
    assert tuple(LEARNERS) == names.METHODS


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports, at the top or inside functions."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")[: len(package.split(".")) - node.level + 1] \
                    if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                candidates = [target, *(f"{target}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                candidates = [a.name for a in node.names]
            else:
                continue
            found |= {c for c in candidates if c in modules and c != name}
        graph[name] = found
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    graph = import_graph()
    assert "mrpm_cli.names" in graph["mrpm_cli.config"]  # the graph sees what config imports
    assert cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_names_and_errors_import_nothing_of_the_package():
    graph = import_graph()
    assert graph["mrpm_cli.names"] == set() and graph["mrpm_cli.errors"] == set()
