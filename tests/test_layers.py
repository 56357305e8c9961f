"""The package's architecture (docs/architecture.md, the README's *Layout* tree), checked on the source with
``ast`` (nothing is imported):

* no module at the package root but ``__init__`` and ``__main__``: one folder per layer, lowest first
  (:data:`LAYERS`), plus the root command packages (``python -m puma_bench.runs`` ...), entry points
  of the app layer that only delegate; the contract kits (``testing``) above the app;
* imports only downward or within a layer, counting imports inside functions; no import cycle,
  ``hydra_plugins/`` included (it imports the app; the package never imports it);
* imports inside functions only of the optional heavy libraries, or of a listed deferred module;
* each third-party library that a layer owns imported only there, exceptions listed;
* size budgets: modules <= 500 lines, functions <= 80 lines, exceptions listed.

Every check is a function of a source tree, and ``test_the_checks_can_fail`` runs each on a small
tree that breaks it.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = "puma_bench"
PLUGINS = "hydra_plugins"

# Lowest first; a module may import modules of its own layer or of a lower one. Same list as docs/architecture.md
# and the README's *Layout* tree. ``testing`` (the plugins' contract kits, for test suites: ours and a plugin
# author's) is above the app, so that nothing in the package imports it (nor pytest with it).
LAYERS = ["core", "indicators", "model", "dynamics", "problem", "optimise", "run", "tracking", "report", "checks",
          "app", "testing"]
TOP = "app"   # the layer of the root's __init__/__main__ and of the command packages
# Root command packages (``python -m puma_bench.<name>``): entry points of the app layer, holding only an
# ``__init__`` (a docstring) and a ``__main__`` that calls ``main`` of the module named here.
COMMANDS = {"runs": "puma_bench.app.runs", "validity": "puma_bench.checks.validity",
            "bench": "puma_bench.checks.bench", "study": "puma_bench.app.study"}
ROOT_MAIN = "puma_bench.app.cli"   # ``python -m puma_bench`` (and the ``puma-bench`` script)
# The one public name a command package may re-export from its module, beside its docstring: the Python
# face of the same command (``puma_bench.runs.load(folder)``, the run table as a data frame; issue 29)
COMMAND_EXPORTS = {"runs": ("load",)}

# Imports inside a function: only of these optional heavy libraries (rerun_cli: rerun-sdk's viewer binary) ...
OPTIONAL_HEAVY = {"optuna", "deap", "rerun", "rerun_cli", "matplotlib", "mlflow"}
# ... or of these, each deferred for a measured reason (the import closure of ``import puma_bench``, of
# the CLI and of the light modules stays what it is; tests/app/test_side_effects.py checks part of it).
DEFERRED = {
    "puma_bench.dynamics.kernel": "numba and the kernel's compile: not imported by `import puma_bench`, "
                                  "load_scenario or the CLI's validation (tests/app/test_side_effects.py)",
    "puma_bench.indicators.metrics": "numba (the archive's dominance kernel): the validity module imports "
                                     "without it",
    "puma_bench.indicators.dominance": "numba: the hypervolume module imports without it (its exact parts serve "
                                       "the validity module and the study's baselines); its Monte Carlo "
                                       "estimators import the kernel on first use",
    "puma_bench.indicators.hypervolume": "moocore: the study's sweeper imports without it (its baselines only)",
    "puma_bench.indicators.pareto": "moocore: `import puma_bench` (tuning) stays light",
    "puma_bench.run.run": "pandas, pyarrow, numba, pymoo: `import puma_bench` (tuning) and the CLI stay light",
    "puma_bench.run.results": "pandas and pyarrow: `import puma_bench` (tuning), the CLI, the rerun tracker "
                              "and the callbacks stay light",
    "puma_bench.report": "pandas, scipy, matplotlib (about 3 s): imported at a sweep's end, by the app's "
                         "launcher in the background while the jobs run (SweepOutputs._start checks "
                         "sys.modules for report.markdown); the package's own __getattr__ imports build_report "
                         "on first use, so that report.manifest (the pre-flight) stays light",
    "puma_bench.app.runs": "imports results (pandas) at its top; the callbacks import it at a sweep's end",
    "puma_bench.app.folders": "imports results (pandas) at its top; the CLI imports it when a job starts",
    "puma_bench.app.preflight": "imports results (pandas) at its top; the CLI imports it once the call is valid",
    "puma_bench.app.study": "subclasses Hydra's BasicSweeper: imported only after Hydra's first plugin scan "
                            "(Plugins.instance(), in cli.main), which re-executes hydra's core plugin modules "
                            "in place, so that its base class is the one Hydra then uses",
    "puma_bench.checks.validity": "pandas: the study's sweeper imports it only to write its report",
    "puma_bench.optimise.backends.pymoo_backend": "pymoo: TuningProblem.pymoo() and checks.validity's NSGA-II run "
                                                  "only",
    "puma_bench.optimise.operators": "pymoo: config.validate only (`import puma_bench.app.config` stays light)",
    "pymoo": "checks.validity's own NSGA-II run (its module imports without pymoo)",
    "hydra": "checks.bench composes the default config only in its sections (outside app: its module imports "
             "without Hydra)",
    "pyarrow": "tracking.rerun_draw's Arrow columns, used only with rerun (its module imports without it)",
    "submitit": "app.slurm's launcher, as Hydra's submitit plugin does: imported only to launch (every CLI call "
                "imports the launcher's module to register its config)",
    "puma_bench.run.verify": "pandas (run.results) and the run's modules: only `python -m puma_bench.study "
                             "--verify` re-runs runs",
    "numba.core": "core.cpu_target reads numba's codegen only in describe(): pin() runs before numba starts, "
                  "so its module must not import it",
    "numpy._core._multiarray_umath": "numpy's dispatch table: core.cpu_target reads it only in describe() (pin() "
                                     "runs before numpy starts, so its module must not import it), "
                                     "core.disk_cache in a cache key",
    "fcntl": "POSIX only: run.folder_lock imports where fcntl is missing, its lock needs it",
}

# Third-party libraries and the layers that own them (hydra_plugins may import Hydra too); pytest only in
# the contract kits (a test dependency: the package runs without it).
CONFINED = {"rerun": {"tracking"}, "rerun_cli": {"tracking"}, "mlflow": {"tracking"}, "pymoo": {"optimise"},
            "deap": {"optimise"}, "optuna": {"optimise"}, "hydra": {"app"}, "omegaconf": {"app"}, "pytest": {"testing"},
            "_pytest": {"testing"}, "statsmodels": {"report"}}
# (module, library): why it is imported outside its layer
CONFINED_EXCEPTIONS = {
    ("puma_bench.checks.validity", "pymoo"): "the validity check's NSGA-II algorithm, run step by step from its "
                                             "uniform first population on the back end's pymoo problem "
                                             "(PymooProblem, the one adapter)",
    ("puma_bench.run.tuning", "optuna"): "TuningProblem.optuna(): the Optuna objective's distributions",
    ("puma_bench.core.paths", "omegaconf"): "to_plain: the model's loaders accept a Hydra DictConfig",
    ("puma_bench.report.loading", "omegaconf"): "reads a sweep's multirun.yaml (the recorded report question)",
    ("puma_bench.report.sections", "omegaconf"): "reads a run's .hydra/config.yaml to re-simulate its best run",
    ("puma_bench.checks.bench", "hydra"): "the benchmark composes the app's default config",
    ("puma_bench.checks.bench", "omegaconf"): "the benchmark composes the app's default config",
}

MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
# modules over the budget: why
BIG_MODULES = {
    "puma_bench.core.settings": "the rules and every group's schema in one place (its docstring), the "
                                "trackers' too: a value's type and range are found in one file (the robot "
                                "files' physics, a schema of its own, is core.robot_schema)",
    "puma_bench.dynamics.kernel": "one numba kernel: the block loop and its stages share compiled helpers "
                                  "(splitting the compiled module changes the cache)",
}
# functions over the budget (module, qualified name): why
BIG_FUNCTIONS = {
    ("puma_bench.dynamics.kernel", "_simulate_block"): "the kernel's block loop: one compiled loop over the "
                                                       "samples, all stages inline",
    # pages of markdown written top to bottom in the order they print (their parts are the helpers of
    # report.answer / report.format); cut further, each piece would take the same dozen arguments
    ("puma_bench.report.sections", "section_md"): "one problem's appendix page, in print order",
    ("puma_bench.report.suite_page", "suite_md"): "the suite's appendix page, in print order",
    ("puma_bench.report.markdown", "build_report"): "the report's files in the order they are written",
}


# ---- the source tree ---------------------------------------------------------------------------------


def module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def sources(root: Path = ROOT) -> dict[str, Path]:
    """Every module of the package and of hydra_plugins (the package's conf/ holds no code)."""
    files = sorted((root / PKG).rglob("*.py")) + sorted((root / PLUGINS).rglob("*.py"))
    return {module_name(root, p): p for p in files}


def import_nodes(tree: ast.AST):
    """(node, inside_a_function) for every import statement of a module."""
    inside: set[int] = set()
    for f in ast.walk(tree):
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            inside.update(id(n) for n in ast.walk(f) if n is not f)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, id(node) in inside


def targets(name: str, path: Path, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The absolute names an import statement reaches: modules, and module.attribute for a from-import."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:
        base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    return [mod] + [f"{mod}.{a.name}" for a in node.names]


def resolve(target: str, known: set[str]) -> str | None:
    while target and target not in known:   # a name imported from a module, or a sub-module path
        target = target.rpartition(".")[0]
    return target or None


def graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the package (and hydra_plugins) modules it imports, anywhere in the file. An edge into a
    package's own ``__init__`` from below it is not a layer edge (it is imported with any of its
    sub-modules), except the root's: ``from puma_bench import x`` is an import of the app layer."""
    srcs = sources(root)
    known = set(srcs)
    out: dict[str, set[str]] = {}
    for name, path in srcs.items():
        edges = set()
        for node, _ in import_nodes(ast.parse(path.read_text(), str(path))):
            for t in targets(name, path, node):
                m = resolve(t, known)
                if m and m != name and (m == PKG or not name.startswith(m + ".")):
                    edges.add(m)
        out[name] = edges
    return out


def layer_of(name: str) -> int:
    """Index in LAYERS; the root's __init__/__main__ and the command packages are the app's (TOP),
    hydra_plugins is above every layer."""
    parts = name.split(".")
    if parts[0] == PLUGINS:
        return len(LAYERS)
    if name in (PKG, f"{PKG}.__main__") or (len(parts) > 1 and parts[1] in COMMANDS):
        return LAYERS.index(TOP)
    if len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    raise AssertionError(f"module {name} is in no layer: put it in one of the folders {LAYERS}")


def layer_name(i: int) -> str:
    return LAYERS[i] if i < len(LAYERS) else PLUGINS


def third_party(root_name: str) -> bool:
    return root_name not in sys.stdlib_module_names and root_name not in (PKG, PLUGINS, "__future__")


# ---- the checks (each returns its violations) --------------------------------------------------------


def root_modules(root: Path = ROOT) -> list[str]:
    return sorted(p.name for p in (root / PKG).glob("*.py") if p.name not in ("__init__.py", "__main__.py"))


def unknown_folders(root: Path = ROOT) -> list[str]:
    folders = {p.name for p in (root / PKG).iterdir() if p.is_dir() and any(p.rglob("*.py"))}
    return sorted(folders - set(LAYERS) - set(COMMANDS))


def _only_docstring(tree: ast.Module, target: str = "", exports=()) -> bool:
    """A docstring, then at most ``from <target> import <exports>`` and ``__all__`` naming them."""
    head, rest = tree.body[:1], tree.body[1:]
    if not (len(head) == 1 and isinstance(head[0], ast.Expr) and isinstance(head[0].value, ast.Constant)):
        return False
    if not rest:
        return True
    allowed = {f"from {target} import {', '.join(exports)}", f"__all__ = {list(exports)!r}"} if exports else set()
    return all(ast.unparse(s) in allowed for s in rest)


def _delegates(tree: ast.Module, target: str) -> bool:
    """``from <target> import main`` and ``if __name__ == "__main__": main()`` (or ``raise SystemExit(main())``),
    an optional docstring first; nothing else."""
    body = [s for s in tree.body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
    if len(body) != 2:
        return False
    imp, guard = body
    calls = {"main()", "raise SystemExit(main())"}
    return (isinstance(imp, ast.ImportFrom) and imp.module == target and [a.name for a in imp.names] == ["main"]
            and not imp.level and isinstance(guard, ast.If) and ast.unparse(guard.test) == "__name__ == '__main__'"
            and [ast.unparse(s) for s in guard.body] in ([c] for c in calls) and not guard.orelse)


def command_violations(root: Path = ROOT) -> list[str]:
    bad = []
    main = root / PKG / "__main__.py"
    if not _delegates(ast.parse(main.read_text()), ROOT_MAIN):
        bad.append(f"{PKG}/__main__.py must only call {ROOT_MAIN}.main")
    for cmd, target in COMMANDS.items():
        folder = root / PKG / cmd
        files = sorted(p.name for p in folder.iterdir() if p.is_file() and p.suffix == ".py")
        if files != ["__init__.py", "__main__.py"]:
            bad.append(f"{PKG}/{cmd}/ holds {files}, only __init__.py and __main__.py")
            continue
        if not _only_docstring(ast.parse((folder / "__init__.py").read_text()), target, COMMAND_EXPORTS.get(cmd, ())):
            bad.append(f"{PKG}/{cmd}/__init__.py must hold only a docstring (and the re-exports of COMMAND_EXPORTS)")
        if not _delegates(ast.parse((folder / "__main__.py").read_text()), target):
            bad.append(f"{PKG}/{cmd}/__main__.py must only call {target}.main")
    return bad


def upward_imports(root: Path = ROOT) -> list[str]:
    return [f"{a} ({layer_name(layer_of(a))}) imports {b} ({layer_name(layer_of(b))})"
            for a, edges in sorted(graph(root).items()) for b in sorted(edges) if layer_of(b) > layer_of(a)]


def import_cycle(root: Path = ROOT) -> list[str]:
    g = graph(root)
    state: dict[str, int] = {}
    stack: list[str] = []
    found: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(g.get(n, ())):
            if state.get(m) == 1 and not found:
                found.append(" -> ".join(stack[stack.index(m):] + [m]))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n)
    return found


def _deferred(target: str) -> str | None:
    return next((d for d in DEFERRED if target == d or target.startswith(d + ".")), None)


def imports_inside_functions(root: Path = ROOT) -> tuple[list[str], set[str]]:
    """(violations, the DEFERRED entries in use)."""
    srcs = sources(root)
    known = set(srcs)
    bad, used = [], set()
    for name, path in srcs.items():
        for node, inside in import_nodes(ast.parse(path.read_text(), str(path))):
            if not inside:
                continue
            ts = targets(name, path, node)
            if ts[0].split(".")[0] in OPTIONAL_HEAVY:
                continue
            # the modules reached: the named module, or the sub-modules imported from a package
            mods = [m for m in {resolve(t, known) for t in ts[1:]} | {resolve(ts[0], known)} if m] \
                if ts[0].split(".")[0] in (PKG, PLUGINS) else [ts[0]]
            deep = [m for m in mods if not any(o != m and o.startswith(m + ".") for o in mods)] or mods
            hits = [_deferred(m) for m in deep]
            if all(hits):
                used.update(hits)
            else:
                bad.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)} inside a function "
                           "(move it to the module's top, or list it in DEFERRED with the reason)")
    return bad, used


def confinement_violations(root: Path = ROOT) -> tuple[list[str], set[tuple[str, str]]]:
    """(violations, the CONFINED_EXCEPTIONS in use)."""
    bad, used = [], set()
    for name, path in sources(root).items():
        layer = name.split(".")[1] if name.startswith(PKG + ".") else name.split(".")[0]
        for node, _ in import_nodes(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level:
                continue
            for lib in {t.split(".")[0] for t in targets(name, path, node)[:1 if isinstance(node, ast.ImportFrom)
                                                                              else None]}:
                owners = CONFINED.get(lib)
                if owners is None or layer in owners or (name.startswith(PLUGINS) and lib in ("hydra", "omegaconf")):
                    continue
                if (name, lib) in CONFINED_EXCEPTIONS:
                    used.add((name, lib))
                else:
                    bad.append(f"{name} imports {lib} (owned by {', '.join(sorted(owners))}; line {node.lineno})")
    return sorted(set(bad)), used


def size_violations(root: Path = ROOT) -> tuple[list[str], set]:
    """(violations, the BIG_MODULES and BIG_FUNCTIONS entries in use)."""
    bad, used = [], set()
    for name, path in sources(root).items():
        text = path.read_text()
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES:
            (used.add(name) if name in BIG_MODULES else
             bad.append(f"{name}: {n} lines > {MAX_MODULE_LINES}"))

        def walk(node, prefix, name=name):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    q = f"{prefix}{child.name}"
                    if not isinstance(child, ast.ClassDef):
                        length = child.end_lineno - child.lineno + 1
                        if length > MAX_FUNCTION_LINES:
                            (used.add((name, q)) if (name, q) in BIG_FUNCTIONS else
                             bad.append(f"{name}.{q}: {length} lines > {MAX_FUNCTION_LINES}"))
                    walk(child, q + ".")
                else:
                    walk(child, prefix)

        walk(ast.parse(text), "")
    return bad, used


# ---- the tests ---------------------------------------------------------------------------------------


def test_no_module_at_the_package_root():
    assert not root_modules(), f"modules at the package root (move each into its layer's folder): {root_modules()}"


def test_each_top_folder_is_a_layer_or_a_command():
    assert not unknown_folders(), f"folders of {PKG}/ that are neither a layer nor a command: {unknown_folders()}"
    for name in sources():
        layer_of(name)


def test_command_packages_only_delegate():
    assert not command_violations(), "\n".join(command_violations())


def test_no_import_against_the_layers():
    assert not upward_imports(), "\n".join(upward_imports())


def test_no_import_cycle_hydra_plugins_included():
    assert not import_cycle(), "import cycle: " + import_cycle()[0] if import_cycle() else ""


def test_imports_inside_functions_only_of_optional_or_deferred_modules():
    bad, used = imports_inside_functions()
    assert not bad, "\n".join(bad)
    assert used == set(DEFERRED), f"DEFERRED entries no longer used (remove them): {sorted(set(DEFERRED) - used)}"


def test_third_party_libraries_stay_in_their_layer():
    bad, used = confinement_violations()
    assert not bad, "\n".join(bad)
    stale = set(CONFINED_EXCEPTIONS) - used
    assert not stale, f"CONFINED_EXCEPTIONS no longer needed (remove them): {sorted(stale)}"


def test_size_budgets():
    bad, used = size_violations()
    assert not bad, "\n".join(bad) + "\n(split it, or list it with the reason)"
    stale = (set(BIG_MODULES) | set(BIG_FUNCTIONS)) - used
    assert not stale, f"listed as too big but within the budget now (remove them): {sorted(stale, key=str)}"


def test_the_graph_sees_imports_inside_functions_and_hydra_plugins():
    g = graph()
    assert "puma_bench.dynamics.kernel" in g["puma_bench.problem.problem"]   # inside simulate()
    assert "puma_bench.report" in g["puma_bench.app.callbacks"]              # inside on_multirun_end()
    assert "puma_bench.app.study" in g["hydra_plugins.puma_bench_study"]
    assert not any(PLUGINS in m for edges in (e for n, e in g.items() if n.startswith(PKG)) for m in edges)


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    """A copy of the package's sources with ``files`` (path -> text) written over it."""
    for path in sources().values():
        dest = tmp_path / path.relative_to(ROOT)
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_text(path.read_text())
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return tmp_path


@pytest.mark.parametrize("case", ["root_module", "folder", "command", "upward", "cycle", "inside", "confined",
                                  "pytest", "kit", "size"])
def test_the_checks_can_fail(tmp_path, case):
    """Each check on a tree that breaks it (the real tree passes, above)."""
    core = "puma_bench/core/cores.py"
    text = (ROOT / core).read_text()
    app = "puma_bench/app/console.py"
    app_text = (ROOT / app).read_text()
    broken = {
        "root_module": ({"puma_bench/stray.py": "x = 1\n"}, root_modules),
        "folder": ({"puma_bench/misc/thing.py": "x = 1\n"}, unknown_folders),
        "command": ({"puma_bench/runs/__init__.py": '"""doc"""\nfrom puma_bench.app.runs import main\n'},
                    command_violations),
        "upward": ({core: text + "\nfrom puma_bench.app import console\n"}, upward_imports),
        "cycle": ({"puma_bench/core/a.py": "from . import b\n", "puma_bench/core/b.py": "from . import a\n"},
                  import_cycle),
        "inside": ({core: text + "\n\ndef late():\n    from puma_bench.core import paths\n    return paths\n"},
                   lambda root: imports_inside_functions(root)[0]),
        "confined": ({core: text + "\nimport hydra\n"}, lambda root: confinement_violations(root)[0]),
        "pytest": ({app: app_text + "\nimport pytest\n"}, lambda root: confinement_violations(root)[0]),
        "kit": ({app: app_text + "\nfrom puma_bench.testing import BackendContract\n"}, upward_imports),
        "size": ({core: text + "\n\ndef long():\n" + "    x = 1\n" * 90}, lambda root: size_violations(root)[0]),
    }
    files, check = broken[case]
    assert check(_tree(tmp_path, files))


def test_readme_and_architecture_list_the_layers():
    readme = (ROOT / "README.md").read_text()
    tree = readme[readme.index("## Layout"):]
    tree = tree[tree.index("```"):tree.index("```", tree.index("```") + 3)]
    listed = re.findall(r"^  (\w+)/  ", tree, flags=re.M)   # a layer: one folder, then its description
    assert listed == LAYERS, f"README's layout tree, lowest first: {listed}"
    for package in COMMANDS:
        assert f"{package}/" in tree, package
    table = (ROOT / "docs" / "architecture.md").read_text()
    table = table[table.index("## The layers"):]
    assert re.findall(r"^\| `(\w+)/` \|", table, flags=re.M) == LAYERS, "docs/architecture.md's table, lowest first"


def test_tests_mirror_the_layers():
    tests = Path(__file__).parent
    folders = {p.name for p in tests.iterdir() if p.is_dir() and any(p.glob("test_*.py"))}
    assert folders <= set(LAYERS), f"test folders that are not layers: {sorted(folders - set(LAYERS))}"
    names = [p.name for p in tests.rglob("test_*.py")]
    assert len(names) == len(set(names)), "test file names must be unique (pytest's rootdir-based import)"


def test_tests_do_not_import_the_benchmark():
    for p in Path(__file__).parent.rglob("test_*.py"):
        for node in ast.walk(ast.parse(p.read_text())):
            mods = ([a.name for a in node.names] if isinstance(node, ast.Import)
                    else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(m.startswith(("puma_bench.bench", "puma_bench.checks.bench")) for m in mods), p.name
