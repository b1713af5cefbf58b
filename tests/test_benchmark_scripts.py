"""The benchmark scripts name what exists: every ``from fxtquad... import name`` in benchmarks/*.py
(module level or inside a function, where it runs only when that part is asked for) resolves.

The docs quote numbers "printed by ``python benchmarks/X.py PART``"; a part whose import broke
when a helper was renamed would leave those numbers without a command that prints them.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(BENCHMARKS.glob("*.py"))


def _fxtquad_imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "fxtquad":
            for alias in node.names:
                yield node.lineno, node.module, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "fxtquad":
                    yield node.lineno, alias.name, None


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_every_fxtquad_name_a_benchmark_imports_exists(path):
    missing = []
    for line, module, name in _fxtquad_imports(path):
        mod = importlib.import_module(module)
        if name is not None and name != "*" and not hasattr(mod, name):
            try:  # a submodule imported by name
                importlib.import_module(f"{module}.{name}")
            except ImportError:
                missing.append(f"{path.name}:{line}: from {module} import {name}")
    assert not missing, "\n".join(missing)
