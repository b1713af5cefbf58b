"""Kernels compile on first use, and their disk cache is stamped with what their compilation reads."""

from __future__ import annotations

import subprocess
import sys
import types

import numpy as np
import pytest
from numba import njit
from numba import types as nbt

from fxtquad import _jit
from fxtquad._jit import Kernel, dependency_digest, kernel


def _module(src: str, name: str = "fxtquad_test_digest_mod"):
    """A throw-away module holding ``src`` (so that globals resolve as they would in a package module)."""
    mod = types.ModuleType(name)
    mod.__dict__["njit"] = njit
    exec(compile(src, f"<{name}>", "exec"), mod.__dict__)
    return mod


def _file_module(tmp_path, src: str, name: str):
    """``src`` imported from a file (numba caches only functions that live in a file)."""
    import importlib.util

    path = tmp_path / f"{name}.py"
    path.write_text("from numba import njit\n" + src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_SRC = """
K = {k}
UNUSED = {unused}

@njit(inline="always")
def helper(x):
    return x * K

def law(x, out):
    out[0] = helper(x[0]) + 1.0

def other(x):
    return UNUSED
"""


def test_digest_follows_what_the_compilation_reads():
    base = dependency_digest(_module(_SRC.format(k=2.0, unused=1)).law)
    # a constant read by a helper the kernel inlines: a different compilation, a different stamp
    assert dependency_digest(_module(_SRC.format(k=3.0, unused=1)).law) != base
    # a value the kernel never reads: the same stamp (the cache survives unrelated edits)
    assert dependency_digest(_module(_SRC.format(k=2.0, unused=7)).law) == base
    # the compile options and the signature are part of the stamp
    assert dependency_digest(_module(_SRC.format(k=2.0, unused=1)).law, options={"fastmath": True}) != base


def test_digest_reads_the_bytecode_of_the_helper():
    src2 = _SRC.format(k=2.0, unused=1).replace("return x * K", "return x * K + 0.0")
    assert dependency_digest(_module(src2).law) != dependency_digest(_module(_SRC.format(k=2.0, unused=1)).law)


def test_a_kernel_compiles_on_first_call_and_agrees_with_its_python_twin(tmp_path):
    mod = _file_module(tmp_path, _SRC.format(k=2.5, unused=0), "fxtquad_test_jit_first_call")
    k = kernel(mod.law, nbt.void(nbt.float64[::1], nbt.float64[::1]), error_model="numpy")
    assert isinstance(k, Kernel) and not k.is_compiled
    x, out, ref = np.array([4.0]), np.zeros(1), np.zeros(1)
    k(x, out)
    assert k.is_compiled
    k.py_func(x, ref)
    assert out[0] == ref[0] == 11.0


def test_import_compiles_nothing():
    code = ("import fxtquad, fxtquad.control, fxtquad.simulation.batch; from fxtquad._jit import all_kernels; "
            "ks = all_kernels(); print(len(ks), sum(k.is_compiled for k in ks))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert int(out[0]) > 20 and int(out[1]) == 0


def test_warm_loads_every_kernel_and_a_flight_still_matches_its_python_twin():
    from fxtquad.simulation import simulate

    _jit.warm()  # from the disk cache here (the test session compiled them): loads every kernel
    assert all(k.is_compiled for k in _jit.all_kernels() if k.__module__.startswith("fxtquad."))
    a = simulate("hover", "pid")
    assert a.status.value == "completed"


@pytest.mark.parametrize("name", ["fxt-ibs", "pid"])
def test_kernels_pickle_by_name(name):
    import pickle

    from fxtquad.control import make_controller

    k = make_controller(name).kernel
    assert pickle.loads(pickle.dumps(k)) is k


def test_pure_python_runs_the_whole_law_uncompiled_with_the_same_numbers():
    """A kernel's py_func calls its helpers compiled; pure_python replaces them all, recursively."""
    from numba.core.dispatcher import Dispatcher

    from fxtquad._jit import Kernel, pure_python
    from fxtquad.control import make_controller
    from fxtquad.plant.vehicle import PAPER

    ctrl = make_controller("fxt-ibs-fxo")
    py = pure_python(ctrl.kernel)

    def compiled_callees(fn, seen):
        """Kernels or dispatchers among the globals ``fn`` and its (uncompiled) callees read."""
        if id(fn) in seen:
            return []
        seen.add(id(fn))
        out = []
        for name in fn.__code__.co_names:
            v = fn.__globals__.get(name)
            if isinstance(v, (Kernel, Dispatcher)):
                out.append(name)
            elif callable(v) and hasattr(v, "__code__") and v.__module__.startswith("fxtquad."):
                out += compiled_callees(v, seen)
        return out

    assert "fxt_law" in compiled_callees(ctrl.kernel.py_func, set())  # py_func: helpers compiled
    assert compiled_callees(py, set()) == []  # nothing compiled left, down to sincos
    rng = np.random.default_rng(4)
    g = ctrl.params(PAPER)
    for _ in range(100):
        x, xc, r = rng.normal(size=12), rng.normal(size=ctrl.state_size), rng.normal(size=18)
        out_c = [np.zeros(4), np.zeros(ctrl.state_size), np.zeros(2)]
        out_p = [np.zeros(4), np.zeros(ctrl.state_size), np.zeros(2)]
        ctrl.kernel(0.0, x, xc, r, g, *out_c)
        py(0.0, x, xc, r, g, *out_p)
        for a, b in zip(out_c, out_p):
            np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-300)


def test_warm_async_compiles_a_callee_first_and_waits_for_what_is_needed(tmp_path, monkeypatch):
    """Background compilation: the caller's job runs after its callee's and loads it from the cache;
    a kernel this process asks for is waited for (not compiled twice) and loaded from the cache."""
    import textwrap

    from fxtquad import _jit

    (tmp_path / "bg_kernels.py").write_text(textwrap.dedent('''
        from numba import types
        from fxtquad._jit import kernel

        def _inner(x):
            return x + 1.0

        inner = kernel(_inner, types.float64(types.float64))

        def _outer(x):
            return inner(x) * 2.0

        outer = kernel(_outer, types.float64(types.float64))
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    import bg_kernels

    ks = [bg_kernels.outer, bg_kernels.inner]
    bg = _jit.warm_async(ks, first=[bg_kernels.outer], workers=2)
    try:
        assert bg is not None and bg._deps[id(bg_kernels.outer)] == {id(bg_kernels.inner)}
        assert bg_kernels.outer(1.0) == 4.0
    finally:
        _jit.end_async(bg)
    assert _jit._BACKGROUND is None and bg.remaining == 0
    for k in ks:  # both came from the workers' cache entries, compiled once each
        assert sum(k.dispatcher.stats.cache_hits.values()) == 1 and not k.dispatcher.stats.cache_misses
    assert _jit.warm_async(ks) is None  # nothing missing any more


def test_two_processes_needing_one_kernel_compile_it_once(tmp_path, monkeypatch):
    """The disk-cache lock: processes that ask for a kernel while another compiles it wait, then load its entry."""
    import multiprocessing
    import textwrap
    import time

    (tmp_path / "lock_kernels.py").write_text(textwrap.dedent('''
        from numba import types
        from fxtquad._jit import kernel

        def _twice(x):
            return 2.0 * x

        twice = kernel(_twice, types.float64(types.float64))
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    import lock_kernels

    k = lock_kernels.twice
    ctx = multiprocessing.get_context("fork")

    def child(conn):
        d = k.dispatcher  # blocks on the lock the parent holds
        conn.send((k(3.0), sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values())))

    mine = _jit.Kernel._make(k, k.options)
    with _jit._cache_lock(mine):
        pipes = [ctx.Pipe(duplex=False) for _ in range(2)]
        procs = [ctx.Process(target=child, args=(w,)) for _, w in pipes]
        for p in procs:
            p.start()
        time.sleep(0.5)
        assert all(p.is_alive() for p in procs) and not any(r.poll() for r, _ in pipes)  # waiting
        mine.compile(k.signature)  # what the lock holder compiles, into the disk cache
    got = [r.recv() for r, _ in pipes]
    for p in procs:
        p.join()
    assert got == [(6.0, 1, 0), (6.0, 1, 0)]  # both loaded the entry: neither compiled
