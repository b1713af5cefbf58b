"""Numba set-up shared by every compiled kernel.

All kernels are compiled ahead of first use with explicit signatures so that the
simulation loop, which receives them as first-class functions, is cached on disk
(``cache=True``) once for every plant/controller/reference combination.

Two details matter for speed and for a correct cache:

* Kernels are compiled without numba's reference-counting runtime (NRT) when they
  can be: with it, every call atomically increments and decrements the count of
  each array argument, about a quarter of a simulation step. A kernel that needs the
  runtime (it allocates an array) is compiled with it instead, transparently.
* numba checks a cached function against its own source file only, yet a kernel
  bakes in what it inlines or reads from other modules (helpers such as
  :func:`sincos`, index constants, the options here). The cache used here is
  therefore also made stale by any change to the package's sources.
"""

import hashlib
import warnings
from pathlib import Path

from numba import njit, types
from numba.core.caching import FunctionCache
from numba.core.errors import NumbaError, NumbaExperimentalFeatureWarning

#: Compilation options for every kernel: cached on disk; IEEE division semantics
#: (x/0 gives inf or nan, which the engine turns into a status, instead of raising).
OPTIONS = {"cache": True, "error_model": "numpy"}


def _package_digest() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


_DIGEST = _package_digest()


class _PackageCache(FunctionCache):
    """numba's on-disk cache, stale as soon as any source file of the package changes."""

    def __init__(self, py_func):
        super().__init__(py_func)
        self._cache_file._source_stamp = (self._cache_file._source_stamp, _DIGEST)


def compile_cached(fn, sig, **options):
    """``njit(sig, cache=True, **options)(fn)``, with the package-aware cache (see module doc)."""
    options.pop("cache", None)
    disp = njit(cache=True, **options)(fn)
    try:
        disp._cache = _PackageCache(disp.py_func)
    except Exception:  # pragma: no cover - numba internals moved: plain numba caching
        pass
    with warnings.catch_warnings():  # first-class function arguments (the engine's blocks) are "experimental"
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        disp.compile(sig)
    disp.disable_compile()
    return disp


def _jit_kernel(fn, sig):
    try:
        return compile_cached(fn, sig, _nrt=False, **OPTIONS)
    except NumbaError:  # needs the runtime (e.g. allocates an array): slower calls, still correct
        return compile_cached(fn, sig, **OPTIONS)


f8 = types.float64
i8 = types.int64
vec = types.float64[::1]

# Block signatures (the flight is wired from blocks of these kinds; see simulation/engine.py).
#: Plant right-hand side ``rhs(t, x, uin, p, dx)``: x the plant state, uin the plant input
#: (:data:`fxtquad.plant.quadrotor.PLANT_INPUT_SIZE` entries), p params, dx out.
PLANT_SIG = types.void(f8, vec, vec, vec, vec)
#: Plant output map ``out(x, p, y)``: the eq. 7 state y (12,) the controller and sensors see.
OUTPUT_SIG = types.void(vec, vec, vec)
#: Plant projection ``proj(x, p)`` after each step (e.g. renormalising a quaternion), in place.
PROJECT_SIG = types.void(vec, vec)
#: Actuator ``act(t, xa, cmd, p, uin, dxa, sig)``: from its continuous state xa and the
#: held command cmd (4,), writes the applied inputs uin[0:4], dxa and its logged signals sig.
ACTUATOR_SIG = types.void(f8, vec, vec, vec, vec, vec, vec)
#: Discrete block ``blk(k, t, y, p, s, out)`` advanced once per step k (environment, sensor):
#: reads y, updates its own state s in place, writes its output out.
DISCRETE_SIG = types.void(i8, f8, vec, vec, vec, vec)
#: Controller ``ctrl(t, x, xc, r, g, u, dxc, aux)``; u (4,), dxc like xc, aux out.
CONTROLLER_SIG = types.void(f8, vec, vec, vec, vec, vec, vec, vec)
#: Reference ``ref(t, p, r)``; r (18,) out, layout in :mod:`fxtquad.reference.base`.
REFERENCE_SIG = types.void(f8, vec, vec)

PLANT_FN = types.FunctionType(PLANT_SIG)
OUTPUT_FN = types.FunctionType(OUTPUT_SIG)
PROJECT_FN = types.FunctionType(PROJECT_SIG)
ACTUATOR_FN = types.FunctionType(ACTUATOR_SIG)
DISCRETE_FN = types.FunctionType(DISCRETE_SIG)
CONTROLLER_FN = types.FunctionType(CONTROLLER_SIG)
REFERENCE_FN = types.FunctionType(REFERENCE_SIG)


def jit_plant(fn):
    """Compile a plant right-hand side with the plant signature."""
    return _jit_kernel(fn, PLANT_SIG)


def jit_output(fn):
    """Compile a plant output map with the output signature."""
    return _jit_kernel(fn, OUTPUT_SIG)


def jit_project(fn):
    """Compile a plant projection with the projection signature."""
    return _jit_kernel(fn, PROJECT_SIG)


def jit_actuator(fn):
    """Compile an actuator kernel with the actuator signature."""
    return _jit_kernel(fn, ACTUATOR_SIG)


def jit_discrete(fn):
    """Compile a discrete block (environment, sensor) with the discrete signature."""
    return _jit_kernel(fn, DISCRETE_SIG)


def jit_controller(fn):
    """Compile a controller kernel with the controller signature."""
    return _jit_kernel(fn, CONTROLLER_SIG)


def jit_reference(fn):
    """Compile a reference kernel with the reference signature."""
    return _jit_kernel(fn, REFERENCE_SIG)


def jit_helper(fn):
    """Compile an inlinable scalar helper (no fixed signature)."""
    return njit(inline="always", **OPTIONS)(fn)


# --- a fused sine/cosine ------------------------------------------------------
# The plant needs sin and cos of the same three angles at every RK4 stage; libm's
# separate calls are about half the cost of a simulation step. This is fdlibm's
# kernel (Cody-Waite reduction by pi/2, degree-13/14 minimax polynomials, error
# below 1 ulp for |x| < 1e5 rad); larger arguments fall back to libm.
import math as _math

_PIO2_1 = 1.57079632673412561417e00
_PIO2_1T = 6.07710050650619224932e-11
_INV_PIO2 = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@njit(inline="always", **OPTIONS)
def sincos(x):
    """``(sin(x), cos(x))`` in one pass, within 1 ulp of libm for |x| < 1e5 rad."""
    if abs(x) < 0.78:
        # below pi/4 the reduction gives n = 0 and r = x exactly: skipping it changes
        # no bit and shortens the dependency chain (attitude angles are mostly here)
        r = x
        q = 0
    elif abs(x) < 1e5:
        n = _math.floor(x * _INV_PIO2 + 0.5)
        r = (x - n * _PIO2_1) - n * _PIO2_1T
        q = int(n) & 3
    else:
        return _math.sin(x), _math.cos(x)
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


# --- a fast two-argument arctangent ---------------------------------------------
# The rigid body's output map needs three atan2 per step (its ZYX Euler angles);
# libm's calls are most of that map's cost. This is fdlibm's atan (s_atan.c: reduction
# to |x| < 7/16 about 0.5, 1, 1.5 and infinity, hi/lo parts of atan at those points,
# an 11-term odd polynomial; error below 1 ulp), with atan2's quadrant logic; x = 0 and
# non-finite cases fall back to libm. Within 1 ulp of libm (tested).
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01, 9.82793723247329054082e-01,
            1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17, 1.39033110312309984516e-17,
            6.12323399573676603587e-17)
_AT0, _AT1, _AT2, _AT3 = 3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01, \
    -1.11111104054623557880e-01
_AT4, _AT5, _AT6, _AT7 = 9.09088713343650656196e-02, -7.69187620504482999495e-02, 6.66107313738753120669e-02, \
    -5.83357013379057348645e-02
_AT8, _AT9, _AT10 = 4.97687799461593236017e-02, -3.65315727442169155270e-02, 1.62858201153657823623e-02
_PI_HI = 3.1415926535897931160e+00
_PI_LO = 1.2246467991473531772e-16
_H0, _H1, _H2, _H3 = _ATAN_HI
_L0, _L1, _L2, _L3 = _ATAN_LO


@njit(inline="always", **OPTIONS)
def _atan_nonneg(x):
    """fdlibm's atan for x >= 0 (or +inf, nan)."""
    if x < 0.4375:
        z = x * x
        w = z * z
        s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
        s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
        return x - x * (s1 + s2)
    if x < 1.1875:
        if x < 0.6875:
            hi, lo = _H0, _L0
            x = (2.0 * x - 1.0) / (2.0 + x)
        else:
            hi, lo = _H1, _L1
            x = (x - 1.0) / (x + 1.0)
    elif x < 2.4375:
        hi, lo = _H2, _L2
        x = (x - 1.5) / (1.0 + 1.5 * x)
    else:
        hi, lo = _H3, _L3
        x = -1.0 / x
    z = x * x
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    return hi - ((x * (s1 + s2) - lo) - x)


@njit(inline="always", **OPTIONS)
def atan2(y, x):
    """``atan2(y, x)`` [rad] in ``[-pi, pi]``, within 1 ulp of libm (signed zeros as libm)."""
    if x > 0.0:
        a = _atan_nonneg(abs(y) / x)
    elif x < 0.0:
        a = _PI_HI - (_atan_nonneg(abs(y) / -x) - _PI_LO)
    else:
        return _math.atan2(y, x)
    return _math.copysign(a, y)
