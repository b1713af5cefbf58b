"""Numba set-up shared by every compiled kernel.

All kernels are compiled ahead of first use with explicit signatures so that the
simulation loop, which receives them as first-class functions, is cached on disk
(``cache=True``) once for every plant/controller/reference combination.
"""

from numba import njit, types

f8 = types.float64
vec = types.float64[::1]

#: Plant right-hand side ``rhs(t, x, u, p, dx)``: x (12,), u (4,), p params, dx out (12,).
PLANT_SIG = types.void(f8, vec, vec, vec, vec)
#: Controller ``ctrl(t, x, xc, r, g, u, dxc, aux)``; u (4,), dxc like xc, aux (2,) out.
CONTROLLER_SIG = types.void(f8, vec, vec, vec, vec, vec, vec, vec)
#: Reference ``ref(t, p, r)``; r (18,) out, layout in :mod:`fxtquad.reference.base`.
REFERENCE_SIG = types.void(f8, vec, vec)

PLANT_FN = types.FunctionType(PLANT_SIG)
CONTROLLER_FN = types.FunctionType(CONTROLLER_SIG)
REFERENCE_FN = types.FunctionType(REFERENCE_SIG)


def jit_plant(fn):
    """Compile a plant right-hand side with the plant signature."""
    return njit(PLANT_SIG, cache=True)(fn)


def jit_controller(fn):
    """Compile a controller kernel with the controller signature."""
    return njit(CONTROLLER_SIG, cache=True)(fn)


def jit_reference(fn):
    """Compile a reference kernel with the reference signature."""
    return njit(REFERENCE_SIG, cache=True)(fn)


def jit_helper(fn):
    """Compile an inlinable scalar helper (no fixed signature)."""
    return njit(cache=True, inline="always")(fn)
