"""The layering stays visible: lower layers never import upper ones."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "fxtquad"
#: package -> packages it must never import (directly, at any depth of the module).
_ABOVE_BLOCKS = {"scenario", "simulation", "campaign", "experiments", "reporting", "codegen", "cli", "envs", "tuning",
                 "bench"}
FORBIDDEN = {
    # the block contract and the compiler: leaves (the error type is all they may import)
    "blocks": {"plant", "actuators", "environment", "sensors", "control", "reference", "metrics", "params",
               "validation", "outputs"} | _ABOVE_BLOCKS,
    "_jit": {"plant", "actuators", "environment", "sensors", "control", "reference", "metrics", "blocks",
             "errors"} | _ABOVE_BLOCKS,
    # the signals' layouts: a leaf below everything (every kernel indexes by its names)
    "layout": {p.stem for p in SRC.iterdir() if p.suffix == ".py" or (p / "__init__.py").exists()} - {"layout"},
    # the block packages import the contract at the top, never what is built on them
    "plant": _ABOVE_BLOCKS,
    "actuators": {"control"} | _ABOVE_BLOCKS,
    "environment": {"control"} | _ABOVE_BLOCKS,
    "sensors": {"control"} | _ABOVE_BLOCKS,
    "reference": {"plant", "control"} | _ABOVE_BLOCKS,
    "control": _ABOVE_BLOCKS,
    # a scenario is data about blocks: it names them, never what flies, tunes or reports them
    "scenario": {"simulation", "campaign", "experiments", "reporting", "codegen", "cli", "envs", "tuning", "bench"},
    "reporting": {"experiments", "cli", "envs"},
    "simulation": {"experiments", "reporting", "cli", "envs"},
    "metrics": {"experiments", "reporting", "cli", "simulation.simulate", "envs"},
    "codegen": {"experiments", "reporting", "cli", "envs"},
    # the learning environments sit on the engine and the blocks, beside the campaigns
    "envs": {"experiments", "reporting", "cli"},
    # campaigns and tuning sit below the benchmark: the suites and the patch language are scenario data
    "campaign": {"bench", "tuning", "experiments", "cli", "envs"},
    "tuning": {"bench", "experiments", "cli", "envs"},
    "scenario.suite": {"bench", "campaign", "tuning", "experiments", "reporting", "cli", "envs"},
    "scenario.patch": {"bench", "campaign", "tuning", "experiments", "reporting", "cli", "envs", "control",
                       "simulation"},
}


def _imports(path: Path, package: str):
    tree = ast.parse(path.read_text())
    rel = path.relative_to(SRC).with_suffix("").parts
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = list(rel[:len(rel) - node.level])
            yield ".".join(base + ([node.module] if node.module else []))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fxtquad."):
            yield node.module[len("fxtquad."):]


def _files(package: str):
    mod = SRC / f"{package.replace('.', '/')}.py"
    return [mod] if mod.exists() else sorted((SRC / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_upward_imports(package):
    for path in _files(package):
        for mod in _imports(path, package):
            for bad in FORBIDDEN[package]:
                assert not (mod == bad or mod.startswith(bad + ".")), f"{path.relative_to(SRC)} imports {mod}"


def _module_graph(package: str) -> dict:
    """module -> the modules of ``package`` it imports (any depth of the module, function bodies included)."""
    mods = {p.relative_to(SRC).with_suffix("").as_posix().replace("/", "."): p for p in (SRC / package).rglob("*.py")}
    graph = {}
    for name, path in mods.items():
        deps = set()
        for mod in _imports(path, package):
            for other in mods:
                if mod == other or mod.startswith(other + "."):
                    deps.add(other)
            if mod == package:  # ``from . import x``: the names imported are modules
                tree = ast.parse(path.read_text())
                for node in ast.walk(tree):
                    if isinstance(node, ast.ImportFrom) and node.level and node.module is None:
                        deps |= {f"{package}.{a.name}" for a in node.names if f"{package}.{a.name}" in mods}
        graph[name] = deps - {name}
    return graph


@pytest.mark.parametrize("package", ["experiments", "reporting", "campaign", "codegen"])
def test_no_import_cycle_inside_a_package(package):
    """Modules of a package import each other one way only: no cycle, even through function-level imports."""
    graph = _module_graph(package)
    state: dict = {}

    def visit(node, stack):
        state[node] = "open"
        for dep in sorted(graph[node]):
            if state.get(dep) == "open":
                cycle = stack[stack.index(dep):] + [dep]
                pytest.fail(f"import cycle in {package}: {' -> '.join(cycle)}")
            if dep not in state:
                visit(dep, stack + [dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])


#: Package cycles tolerated (none): every cycle across packages fails.
KNOWN_CYCLES: set = set()


def _package_graph() -> dict:
    """top-level package (or module) -> the other ones it imports (function bodies included) -> files."""
    graph: dict = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).with_suffix("").parts
        me = rel[0]
        for node in ast.walk(ast.parse(path.read_text())):
            mods = []
            if isinstance(node, ast.ImportFrom) and node.level:
                base = list(rel[:len(rel) - node.level])
                if node.module is None and not base:  # ``from . import x`` at the top: x are packages
                    mods = [a.name for a in node.names]
                else:
                    mods = [".".join(base + ([node.module] if node.module else []))]
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fxtquad."):
                mods = [node.module[len("fxtquad."):]]
            for mod in mods:
                other = mod.split(".")[0]
                if other and other != me:
                    graph.setdefault(me, {}).setdefault(other, set()).add(str(path.relative_to(SRC)))
    return graph


def test_no_import_cycle_across_packages():
    """No package imports one that imports it back (at any depth, through function-level imports too)."""
    graph = _package_graph()

    def reaches(a, target):
        seen, todo = set(), [a]
        while todo:
            for d in graph.get(todo.pop(), {}):
                if d == target:
                    return True
                if d not in seen:
                    seen.add(d)
                    todo.append(d)
        return False

    bad = [f"{a} -> {b} ({', '.join(sorted(files))})" for a, deps in sorted(graph.items())
           for b, files in sorted(deps.items()) if (a, b) not in KNOWN_CYCLES and reaches(b, a)]
    assert not bad, "import cycles across packages: " + "; ".join(bad)


def test_the_cycle_test_sees_a_cycle(tmp_path, monkeypatch):
    """The test above fails on a circle: two packages importing each other."""
    for name, other in (("alpha", "beta"), ("beta", "alpha")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(f"def f():\n    from ..{other} import g\n")
    monkeypatch.setitem(globals(), "SRC", tmp_path)
    graph = _package_graph()
    assert graph == {"alpha": {"beta": {"alpha/__init__.py"}}, "beta": {"alpha": {"beta/__init__.py"}}}
    with pytest.raises(AssertionError, match="alpha -> beta"):
        test_no_import_cycle_across_packages()
