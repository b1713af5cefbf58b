"""Every public module, class and function of fxtquad says what it is (numpydoc spirit)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import fxtquad


def _public_objects():
    for info in pkgutil.walk_packages(fxtquad.__path__, "fxtquad."):
        if any(part.startswith("_") for part in info.name.split(".")[1:]):
            continue
        mod = importlib.import_module(info.name)
        yield info.name, mod
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{info.name}.{name}", obj
            py = getattr(obj, "py_func", None)  # numba dispatchers: check the Python source
            if py is not None:
                yield f"{info.name}.{name}", py


def test_every_public_object_has_a_docstring():
    missing = [name for name, obj in _public_objects() if not (inspect.getdoc(obj) or "").strip()]
    assert not missing, "missing docstrings: " + ", ".join(missing)
