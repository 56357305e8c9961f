"""The package's layer rule (README, *Layout*), checked on the source: no import cycle among the
package's modules and no import from a lower layer to a higher one, counting imports inside
functions (the import graph is built with ``ast``, nothing is imported)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "puma_bench"

# Lowest first; a module may import modules of its own layer or of a lower one. A name ending in
# "." is a sub-package (every module below it). Same list as README, *Layout*.
LAYERS = [
    ("base", ["paths", "provenance", "schema", "settings", "pareto", "cores", "lifecycle"]),
    ("model", ["robots", "trajectory", "stability", "scenario"]),
    ("dynamics", ["simulation", "kernel"]),
    ("problem", ["interfaces", "problem"]),
    ("backends", ["operators", "backends."]),
    ("run", ["metrics", "results", "run", "tuning"]),
    ("tracking", ["tracking."]),
    ("report", ["report."]),
    ("app", ["config", "console", "runs", "callbacks", "__main__", "bench", "validity", "study", "compose_cache",
             "launcher", "folders", "preflight", "threads", "puma_bench"]),
]

# Known exceptions to the rule (none; an entry here needs a comment saying why).
PENDING: set[tuple[str, str]] = set()


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PKG.rglob("*.py")) if "conf" not in p.relative_to(PKG).parts}


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules that ``name`` imports, anywhere in the file (functions included)."""
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:   # a name imported from a module, or a sub-module path
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def layer_of(name: str) -> int:
    short = name.removeprefix("puma_bench.") if name != "puma_bench" else "puma_bench"
    for i, (_, members) in enumerate(LAYERS):
        for m in members:
            if short == m or (m.endswith(".") and (short + ".").startswith(m)):
                return i
    raise AssertionError(f"module {name} has no layer: add it to LAYERS here and to README, Layout")


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    # a package's __init__ is imported with any of its sub-modules; edges into it are not layer edges
    return {n: {t for t in imports(n, p, known) if not n.startswith(t + ".")} for n, p in mods.items()}


def test_every_module_has_a_layer():
    for name in modules():
        layer_of(name)


def test_no_import_against_the_layers():
    bad = [f"{a} ({LAYERS[layer_of(a)][0]}) imports {b} ({LAYERS[layer_of(b)][0]})"
           for a, targets in graph().items() for b in sorted(targets)
           if layer_of(b) > layer_of(a) and (a, b) not in PENDING]
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    g = {a: {b for b in t if (a, b) not in PENDING} for a, t in graph().items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(g.get(n, ())):
            if state.get(m) == 1:
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(m):] + [m]))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n)


def test_the_graph_sees_imports_inside_functions():
    """The checker itself: __main__ imports the run, and callbacks the report, only inside functions."""
    g = graph()
    assert "puma_bench.run" in g["puma_bench.__main__"]
    assert "puma_bench.report" in g["puma_bench.callbacks"]
    assert "puma_bench.backends" in g["puma_bench.run"]


def test_readme_layout_lists_the_layers():
    text = (PKG.parent / "README.md").read_text()
    layout = text[text.index("## Layout"):]
    for layer, members in LAYERS:
        assert f"**{layer}**" in layout, layer
        for m in members:
            if m != "puma_bench":
                assert f"`{m.rstrip('.')}" in layout, m


def test_tests_do_not_import_the_benchmark():
    for p in Path(__file__).parent.glob("test_*.py"):
        for node in ast.walk(ast.parse(p.read_text())):
            mods = ([a.name for a in node.names] if isinstance(node, ast.Import)
                    else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(m == "puma_bench.bench" or m.startswith("puma_bench.bench.") for m in mods), p.name
