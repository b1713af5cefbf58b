"""The layering stays visible: lower layers never import upper ones."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "fxtquad"
#: package -> packages it must never import (directly, at any depth of the module).
_ABOVE_BLOCKS = {"scenario", "simulation", "campaign", "experiments", "reporting", "codegen", "cli", "envs"}
FORBIDDEN = {
    # the block contract and the compiler: leaves (the error type is all they may import)
    "blocks": {"plant", "actuators", "environment", "sensors", "control", "reference", "metrics", "params",
               "validation", "outputs"} | _ABOVE_BLOCKS,
    "_jit": {"plant", "actuators", "environment", "sensors", "control", "reference", "metrics", "blocks",
             "errors"} | _ABOVE_BLOCKS,
    # the block packages import the contract at the top, never what is built on them
    "plant": _ABOVE_BLOCKS,
    "actuators": {"control"} | _ABOVE_BLOCKS,
    "environment": {"control"} | _ABOVE_BLOCKS,
    "sensors": {"control"} | _ABOVE_BLOCKS,
    "reference": {"plant", "control"} | _ABOVE_BLOCKS,
    "control": _ABOVE_BLOCKS,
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
