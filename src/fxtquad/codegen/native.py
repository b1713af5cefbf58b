"""Compile exported C with the system compiler and check it against the simulator's kernel.

* :func:`compile_shared` builds the generated source (double or float build) with a
  small harness into a shared library, with strict warnings-as-errors flags;
* :class:`NativeLaw` calls it through ctypes: a batch of states in one call, the
  initial state, and a timing loop;
* :class:`NativeController` flies it in the simulator (a :class:`PythonController`);
* :func:`compare_with_kernel` runs both on random states and reports the errors.
"""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import types

from .._jit import CONTROLLER_FN, OPTIONS, kernel
from ..control.base import PythonController
from ..errors import InputError
from .emit import CExport

#: Warnings-as-errors flags every exported source must pass.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")

#: The ctypes harness compiled beside an export (a ``str.format`` template: name, nc, nca, nx).
HARNESS = """\
#include <stdlib.h>
#include "{name}.h"

#define NC {nc}
#define NCA {nca}
#define NX {nx}

static void in_(const double *a, {name}_real *b, int n) {{ int k; for (k = 0; k < n; ++k) b[k] = ({name}_real)a[k]; }}
static void out_(const {name}_real *a, double *b, int n) {{ int k; for (k = 0; k < n; ++k) b[k] = (double)a[k]; }}

void fq_batch(long n, const double *t, const double *x, const double *xc, const double *r,
              double *u, double *dxc, double *aux)
{{
    long i;
    for (i = 0; i < n; ++i) {{
        {name}_real xs[NX], xcs[NCA], rs[18], us[4] = {{0}}, dxcs[NCA] = {{0}}, auxs[2] = {{0}};
        in_(x + NX * i, xs, NX);
        in_(xc + NC * i, xcs, NC);
        in_(r + 18 * i, rs, 18);
        {name}_step(({name}_real)t[i], xs, xcs, rs, us, dxcs, auxs);
        out_(us, u + 4 * i, 4);
        out_(dxcs, dxc + NC * i, NC);
        out_(auxs, aux + 2 * i, 2);
    }}
}}

void fq_initial_state(const double *x0, const double *r0, double *xc0)
{{
    {name}_real xs[NX], rs[18], xcs[NCA];
    in_(x0, xs, NX);
    in_(r0, rs, 18);
    {name}_initial_state(xs, rs, xcs);
    out_(xcs, xc0, NC);
}}

/* reps calls of step cycling through n states converted once; returns a checksum */
double fq_repeat(long reps, long n, const double *x, const double *xc, const double *r)
{{
    {name}_real *xs = malloc(sizeof({name}_real) * NX * n), *rs = malloc(sizeof({name}_real) * 18 * n);
    {name}_real *xcs = malloc(sizeof({name}_real) * NCA * n);
    {name}_real u[4], dxc[NCA], aux[2];
    double sum = 0.0;
    long i, k;
    if (!xs || !rs || !xcs) {{ free(xs); free(rs); free(xcs); return -1.0; }}
    for (i = 0; i < n; ++i) {{
        in_(x + NX * i, xs + NX * i, NX);
        in_(r + 18 * i, rs + 18 * i, 18);
        in_(xc + NC * i, xcs + NCA * i, NC);
    }}
    for (k = 0, i = 0; k < reps; ++k) {{
        {name}_step(({name}_real)0.0, xs + NX * i, xcs + NCA * i, rs + 18 * i, u, dxc, aux);
        sum += (double)u[0];
        if (++i == n) i = 0;
    }}
    free(xs); free(rs); free(xcs);
    return sum;
}}
"""


def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on PATH.

    Raises
    ------
    InputError
        None is installed.
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    raise InputError("C compiler: none found (install gcc, or set CC)")


@dataclass
class NativeLaw:
    """An exported controller compiled into a shared library, called through ctypes.

    Attributes
    ----------
    export : CExport
    single : bool
        Whether this is the float build.
    path : Path
        The shared library.
    """

    export: CExport
    single: bool
    path: Path

    def __post_init__(self):
        self._lib = ctypes.CDLL(str(self.path))
        p = ctypes.POINTER(ctypes.c_double)
        self._lib.fq_batch.argtypes = [ctypes.c_long] + [p] * 7
        self._lib.fq_batch.restype = None
        self._lib.fq_initial_state.argtypes = [p, p, p]
        self._lib.fq_initial_state.restype = None
        self._lib.fq_repeat.argtypes = [ctypes.c_long, ctypes.c_long, p, p, p]
        self._lib.fq_repeat.restype = ctypes.c_double
        self._p = p

    def _ptr(self, a):
        return a.ctypes.data_as(self._p)

    def batch(self, t, X, XC, R):
        """Evaluate the C step on every row.

        Parameters
        ----------
        t : (n,) array_like
            Times [s].
        X : (n, nx) array_like
            Plant states (eq. 7 order), then the measurements the law reads (``export.nx`` columns).
        XC : (n, nc) array_like
            Controller states.
        R : (n, 18) array_like
            References.

        Returns
        -------
        U : (n, 4) ndarray
        DXC : (n, nc) ndarray
        AUX : (n, 2) ndarray
        """
        X = np.ascontiguousarray(X, float)
        n = X.shape[0]
        nc = self.export.nc
        t = np.array(np.broadcast_to(np.asarray(t, float), (n,)))
        XC = np.ascontiguousarray(np.reshape(XC, (n, nc)), float)
        R = np.ascontiguousarray(R, float)
        nx = self.export.nx
        if X.shape != (n, nx) or R.shape != (n, 18):
            raise ValueError(f"X must be (n, {nx}) and R (n, 18)")
        U = np.zeros((n, 4))
        DXC = np.zeros((n, max(nc, 1)))
        AUX = np.zeros((n, 2))
        XCp = XC if nc else np.zeros((n, 1))
        self._lib.fq_batch(n, self._ptr(t), self._ptr(X), self._ptr(XCp), self._ptr(R), self._ptr(U),
                           self._ptr(DXC), self._ptr(AUX))
        return U, DXC[:, :nc], AUX

    def initial_state(self, x0, r0) -> np.ndarray:
        """``<name>_initial_state(x0, r0)``, shape (nc,)."""
        x0 = np.ascontiguousarray(x0, float)
        r0 = np.ascontiguousarray(r0, float)
        xc0 = np.zeros(max(self.export.nc, 1))
        self._lib.fq_initial_state(self._ptr(x0), self._ptr(r0), self._ptr(xc0))
        return xc0[:self.export.nc]

    def repeat(self, reps: int, X, XC, R) -> float:
        """Call the step ``reps`` times cycling through the given states (for timing); a checksum."""
        X = np.ascontiguousarray(X, float)
        n = X.shape[0]
        XC = np.ascontiguousarray(np.reshape(XC, (n, self.export.nc)), float) if self.export.nc else np.zeros((n, 1))
        R = np.ascontiguousarray(R, float)
        return self._lib.fq_repeat(int(reps), n, self._ptr(X), self._ptr(XC), self._ptr(R))


def write_export(export: CExport, out_dir) -> dict:
    """Write the export's files into ``out_dir`` (created if needed); returns name -> path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for fname, text in export.files.items():
        p = out / fname
        p.write_text(text)
        written[fname] = p
    return written


def compile_shared(export: CExport, *, single: bool = False, work_dir=None, flags=("-O2",),
                   compiler: str | None = None, harness: str | None = None) -> NativeLaw:
    """Write, compile (strict flags) and load an export with the test harness.

    Parameters
    ----------
    export : CExport
    single : bool
        Build with ``<NAME>_FLOAT`` (single precision).
    work_dir : path, optional
        Where to build (default: a fresh temporary directory, kept while loaded).
    flags : sequence of str
        Optimisation flags, after ``-ffp-contract=off`` (which keeps the double build
        rounding exactly as the kernel does on FMA-capable machines; flags may override it).
    compiler : str, optional
        C compiler (default :func:`find_compiler`).
    harness : str, optional
        Replacement for the ctypes harness template (same entry points; benchmarks).

    Returns
    -------
    NativeLaw

    Raises
    ------
    RuntimeError
        Compilation failed (warnings count: ``-Werror``).
    """
    cc = compiler or find_compiler()
    work = Path(work_dir or tempfile.mkdtemp(prefix=f"fxtquad-{export.name}-"))
    write_export(export, work)
    harness_path = work / "fq_harness.c"
    harness_path.write_text((harness or HARNESS).format(name=export.name, nc=export.nc, nca=max(export.nc, 1),
                                                        nx=export.nx))
    tag = "f32" if single else "f64"
    lib = work / f"lib{export.name}_{tag}.so"
    cmd = [cc, *STRICT_FLAGS, "-ffp-contract=off", *flags, "-fPIC", "-shared",
           str(work / f"{export.name}.c"), str(harness_path), "-o", str(lib), "-lm"]
    if single:
        cmd.insert(1, f"-D{export.name.upper()}_FLOAT")
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return NativeLaw(export, single, lib)


# --- the kernel side, vectorised --------------------------------------------------------
def _kernel_batch(kernel, g, t, X, XC, R, U, DXC, AUX):
    for i in range(X.shape[0]):
        kernel(t[i], X[i], XC[i], R[i], g, U[i], DXC[i], AUX[i])


_M = types.float64[:, ::1]
_V = types.float64[::1]
#: The compiled batch loop (compiled on first use, cached on disk).
_batch_loop = kernel(_kernel_batch, types.void(CONTROLLER_FN, _V, _V, _M, _M, _M, _M, _M, _M), **OPTIONS)


def kernel_batch(ctrl, vehicle, t, X, XC, R):
    """The simulator's compiled kernel on every row (one compiled loop); returns (U, DXC, AUX)."""
    X = np.ascontiguousarray(X, float)
    n = X.shape[0]
    nc = ctrl.state_size
    t = np.array(np.broadcast_to(np.asarray(t, float), (n,)))
    XC = np.ascontiguousarray(np.reshape(XC, (n, nc)), float)
    U = np.zeros((n, 4))
    DXC = np.zeros((n, nc))
    AUX = np.zeros((n, 2))
    _batch_loop(ctrl.kernel, np.ascontiguousarray(ctrl.params(vehicle), float), t, X, XC,
           np.ascontiguousarray(R, float), U, DXC, AUX)
    return U, DXC, AUX


def random_cases(rng: np.random.Generator, n: int, nc: int, nx: int = 12):
    """Random (t, x, xc, r) spanning zero, tiny, ordinary and large errors.

    The error scale of each case is one of 0, 1e-300, 1e-12, 1e-3, 1 and 100 [m, m/s];
    angle errors are at most 1.5 rad and rates at most 5 rad/s. Cases with errors of
    1e-12 or less sit on a reference at the origin so that the error is exactly the
    scale. Controller states are drawn on the same scales (filter states near the
    attitude angles). With ``nx > 12`` the law also reads the specific force (body axes
    [m/s^2]): up to 30 m/s^2 per axis plus gravity along body z, drawn after everything
    else (so the first 12 columns do not depend on nx).

    Returns
    -------
    t : (n,) ndarray
    x : (n, nx) ndarray
    xc : (n, nc) ndarray
    r : (n, 18) ndarray
    """
    from ..plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z

    x = np.zeros((n, 12))
    r = np.zeros((n, 18))
    scale = rng.choice([0.0, 1e-300, 1e-12, 1e-3, 1.0, 100.0], size=n)
    ang = np.minimum(scale, 1.5)
    r[:, 0:3] = rng.uniform(-50, 50, (n, 3))
    r[:, 3:6] = rng.uniform(-5, 5, (n, 3))
    r[:, 6:9] = rng.uniform(-3, 3, (n, 3))
    r[:, 9:15] = rng.uniform(-1, 1, (n, 6))
    r[:, 15] = rng.uniform(-math.pi, math.pi, n)
    r[:, 16:18] = rng.uniform(-0.5, 0.5, (n, 2))
    tiny = scale <= 1e-12
    r[tiny] = 0.0
    sign = rng.choice([-1.0, 1.0], size=(n, 12))
    for k, (i, j) in enumerate(((X, 0), (Y, 1), (Z, 2), (DX, 3), (DY, 4), (DZ, 5))):
        x[:, i] = r[:, j] - sign[:, k] * scale
    x[:, PHI] = sign[:, 6] * ang * rng.uniform(0, 1, n)
    x[:, THETA] = sign[:, 7] * ang * rng.uniform(0, 1, n)
    x[:, PSI] = r[:, 15] - sign[:, 8] * ang
    x[:, DPHI] = sign[:, 9] * np.minimum(scale, 5.0)
    x[:, DTHETA] = sign[:, 10] * np.minimum(scale, 5.0)
    x[:, DPSI] = sign[:, 11] * np.minimum(scale, 5.0)
    xc = rng.uniform(-1, 1, (n, nc)) * np.minimum(scale, 1.0)[:, None]
    t = rng.uniform(0, 100, n)
    if nx > 12:
        extra = rng.uniform(-30, 30, (n, nx - 12)) * np.minimum(scale, 1.0)[:, None]
        extra[:, 2:3] += 9.81  # the specific force of hover along body z
        x = np.concatenate([x, extra], axis=1)
    return t, x, xc, r


@dataclass(frozen=True)
class Comparison:
    """Largest disagreement between a C build and the kernel over a batch of cases.

    Attributes
    ----------
    cases : int
        Number of states compared.
    max_rel : float
        Largest ``|c - k| / |k|`` over outputs with ``|k| > atol / rtol`` (u, dxc, aux).
    max_abs_small : float
        Largest ``|c - k|`` over the other outputs.
    worst_scaled : float
        Largest ``|c - k| / max(|k|, scale)``, the scale of each output being its RMS over the batch.
    nonfinite_mismatch : int
        Outputs finite in one and non-finite in the other.
    """

    cases: int
    max_rel: float
    max_abs_small: float
    worst_scaled: float
    nonfinite_mismatch: int

    def within(self, rtol: float, atol: float) -> bool:
        """Whether every output agrees within ``rtol`` relative or ``atol`` absolute."""
        return self.nonfinite_mismatch == 0 and self.max_rel <= rtol and self.max_abs_small <= atol


def compare_outputs(c_out, k_out, rtol=1e-12, atol=1e-15) -> Comparison:
    """Compare (U, DXC, AUX) of the C build against the kernel's (see :class:`Comparison`)."""
    c = np.concatenate([np.reshape(a, (a.shape[0], -1)) for a in c_out], axis=1)
    k = np.concatenate([np.reshape(a, (a.shape[0], -1)) for a in k_out], axis=1)
    fin_c, fin_k = np.isfinite(c), np.isfinite(k)
    mismatch = int(np.sum(fin_c != fin_k) + np.sum((~fin_c & ~fin_k) & ~((c == k) | (np.isnan(c) & np.isnan(k)))))
    both = fin_c & fin_k
    err = np.where(both, np.abs(c - k), 0.0)
    big = both & (np.abs(k) > atol / rtol)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(big, err / np.where(big, np.abs(k), 1.0), 0.0)
        scale = np.sqrt(np.mean(np.where(both, k, 0.0) ** 2, axis=0))
        scaled = err / np.maximum(np.abs(np.where(both, k, 0.0)), np.where(scale > 0, scale, 1.0))
    return Comparison(cases=c.shape[0], max_rel=float(rel.max(initial=0.0)),
                      max_abs_small=float(np.where(big, 0.0, err).max(initial=0.0)),
                      worst_scaled=float(scaled.max(initial=0.0)), nonfinite_mismatch=mismatch)


def compare_with_kernel(ctrl, vehicle, law: NativeLaw, n: int = 100_000, seed: int = 11) -> Comparison:
    """Run the C build and the simulator's kernel on ``n`` random cases (:func:`random_cases`)."""
    t, x, xc, r = random_cases(np.random.default_rng(seed), n, ctrl.state_size, ctrl.input_size)
    return compare_outputs(law.batch(t, x, xc, r), kernel_batch(ctrl, vehicle, t, x, xc, r))


class NativeController(PythonController):
    """An exported C build flown by the simulator (through ctypes, on the Python path).

    Parameters
    ----------
    law : NativeLaw
        The compiled export.
    """

    def __init__(self, law: NativeLaw):
        self.native = law
        self.name = law.export.controller + ("[c-float]" if law.single else "[c]")
        self.state_names = law.export.state_names
        self.measured = law.export.measured
        nx, nc = law.export.nx, max(law.export.nc, 1)
        # persistent buffers with their ctypes pointers made once: a step is copies and one call
        self._bufs = [np.zeros(1), np.zeros(nx), np.zeros(nc), np.zeros(18), np.zeros(4), np.zeros(nc), np.zeros(2)]
        self._ptrs = [law._ptr(b) for b in self._bufs]

    def initial_state(self, x0, r0, vehicle):
        """``<name>_initial_state`` in C (the vehicle is baked in)."""
        return self.native.initial_state(x0, r0)

    def law(self, t, x, xc, r, vehicle):
        """One C step; the vehicle argument is ignored (baked in at export)."""
        tb, xb, xcb, rb, ub, dxcb, auxb = self._bufs
        nc = self.native.export.nc
        tb[0] = t
        xb[:] = x
        xcb[:nc] = xc
        rb[:] = r
        self.native._lib.fq_batch(1, *self._ptrs)
        return ub.copy(), dxcb[:nc].copy(), auxb.copy()
