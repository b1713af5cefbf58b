"""A controller written in Python, called from inside the compiled loop.

The engine's loop stays compiled (plant, RK4, actuator, environment, sensor, reference,
logging, online metrics); only the controller call leaves it. The controller slot holds
:data:`python_call_kernel`, a compiled kernel of the controller signature whose parameters
are ``g = [callback address, buffer address, buffer length]``. At each control step it

1. copies ``t``, ``x``, ``xc`` and ``r`` into a buffer the Python side owns
   (``[t, x (12), xc (nc), r (18), u (4), dxc (nc), aux (na)]``),
2. calls a C-callable function pointer (a ``ctypes`` callback) that runs
   ``controller.compute(t, x, xc, r, model)`` on numpy views of that buffer and writes the
   outputs back into it,
3. copies ``u``, ``dxc`` and ``aux`` out.

The callback costs a few hundred nanoseconds; the law is called with the same arguments as
on the uncompiled path (:func:`fxtquad.simulation.engine._loop`), so a flight gives the same
numbers. An exception raised by the law cannot cross compiled code: it is kept, the
command is made non-finite (the loop stops at that step), and once the loop has returned
:meth:`LawErrors.outcome` turns it into the flight's status ``controller-error`` with the
exception's one-line message (``engine.run`` and the Stepper do). A law that returns an
output of the wrong shape (``u`` of 7 entries at the hundredth call) fails the same way: it is
never broadcast, and so does a law that calls ``os._exit`` (refused during the flight:
:func:`fxtquad.lifeline.exit_refused`). Only an interrupt (``KeyboardInterrupt``,
``SystemExit``) raised inside the law is raised again after the loop, since it is the user's,
not the law's.

Addresses travel in the float64 parameter vector; user-space addresses are below 2^53, so the
conversion is exact (checked).
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.extending import intrinsic

from .._jit import jit_controller
from ..lifeline import ExitRefused
from ..control.base import PythonController

#: Entries of ``g``: the callback's address, the buffer's address and its length.
G_CALLBACK, G_BUFFER, G_LENGTH = range(3)
_EXACT = 2 ** 53


@intrinsic
def _call_address(typingctx, addr):
    """Call ``void f(void)`` at the integer address ``addr``."""
    sig = types.void(types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [])
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _float_pointer(typingctx, addr):
    """The integer address ``addr`` as a ``double *``."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@jit_controller
def python_call_kernel(t, x, xc, r, g, u, dxc, aux):
    """Hand ``(t, x, xc, r)`` to the Python controller and take ``(u, dxc, aux)`` back (module docstring)."""
    buf = carray(_float_pointer(int(g[G_BUFFER])), (int(g[G_LENGTH]),))
    nx = x.shape[0]
    nc = xc.shape[0]
    nr = r.shape[0]
    buf[0] = t
    for i in range(nx):
        buf[1 + i] = x[i]
    for i in range(nc):
        buf[1 + nx + i] = xc[i]
    for i in range(nr):
        buf[1 + nx + nc + i] = r[i]
    _call_address(int(g[G_CALLBACK]))
    o = 1 + nx + nc + nr
    for i in range(u.shape[0]):
        u[i] = buf[o + i]
    o += u.shape[0]
    for i in range(nc):
        dxc[i] = buf[o + i]
    o += nc
    for i in range(aux.shape[0]):
        aux[i] = buf[o + i]


_CALLBACK = ctypes.CFUNCTYPE(None)


def _address(value: int) -> float:
    if not 0 < value < _EXACT:
        raise OverflowError(f"address {value:#x} does not fit a float64 exactly")
    return float(value)


def law_message(err: BaseException) -> str:
    """The one-line message of an exception a law raised: ``"ZeroDivisionError: float division by zero"``."""
    from ..errors import one_line

    text = one_line(err)
    if isinstance(err, ExitRefused):
        return text
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _fit(value, out, what: str) -> None:
    """Copy a law's output ``value`` into the view ``out``; a wrong shape raises (never broadcast)."""
    if getattr(value, "shape", None) != out.shape:
        arr = np.asarray(value, dtype=float)
        if arr.shape != out.shape:
            raise ValueError(f"{what} has shape {arr.shape}, expected {out.shape}")
        value = arr
    out[...] = value


class LawErrors:
    """The first exception a Python law raised during a flight, kept until the loop has returned.

    Attributes
    ----------
    error : BaseException or None
        The first exception the law raised (the loop stopped there).
    """

    error = None

    def _fail(self, err, u) -> None:
        if self.error is None:
            self.error = err
        u[...] = np.nan  # the loop stops at this step (control non-finite)

    def outcome(self) -> str:
        """The law's failure as a one-line message ("" when it did not fail); once per failure.

        Raises
        ------
        KeyboardInterrupt, SystemExit
            An interrupt that arrived while the law ran (not a failure of the law).
        """
        err, self.error = self.error, None
        if err is None:
            return ""
        if not isinstance(err, (Exception, ExitRefused)):
            raise err
        return law_message(err)


class GuardedLaw(LawErrors):
    """A controller as a Python function of the kernel signature (the uncompiled path), its failures kept.

    Parameters
    ----------
    ctrl : Controller
    model : Vehicle
        The controller's nominal model.
    """

    def __init__(self, ctrl, model):
        compute = ctrl.compute

        def ctrl_fn(t, x, xc, r, g, u, dxc, aux):
            try:
                uu, dd, aa = compute(t, x, xc, r, model)
                _fit(uu, u, "u")
                _fit(dd, dxc, "dxc")
                _fit(aa, aux, "aux")
            except BaseException as err:  # noqa: BLE001 - kept, the loop stops, reported after it
                self._fail(err, u)

        self.fn = ctrl_fn


class PythonCall(LawErrors):
    """The Python side of :data:`python_call_kernel` for one flight: buffer, callback, pending error.

    Parameters
    ----------
    ctrl : Controller
        Its ``compute(t, x, xc, r, model)`` is called at every control step.
    model : Vehicle
        The controller's nominal model.
    n_state, n_aux, n_ref, n_x : int
        Sizes of ``xc``, ``aux``, ``r`` and ``x``.

    Attributes
    ----------
    params : (3,) ndarray
        The controller parameters the flight carries (``g``).
    error : BaseException or None
        The first exception the law raised (the loop stopped there).
    """

    def __init__(self, ctrl, model, n_state: int, n_aux: int, n_ref: int, n_x: int = 12):
        sizes = (1, n_x, n_state, n_ref, 4, n_state, n_aux)
        self.buffer = np.zeros(sum(sizes))
        views, start = [], 0
        for n in sizes:
            views.append(self.buffer[start:start + n])
            start += n
        t, x, xc, r, u, dxc, aux = views
        buf = self.buffer
        nan, nd, u_shape, c_shape, a_shape = np.nan, np.ndarray, u.shape, dxc.shape, aux.shape
        # (``a[...] = b`` is numpy's fastest small copy; a law with no state writes no dxc)
        if type(ctrl).compute is PythonController.compute:  # the law itself, as compute() would call it
            law = ctrl.law

            def call():
                try:
                    out = law(buf.item(0), x, xc, r, model)
                    v = out[0]  # the usual case (an array of the right shape) without a call: ~50 ns
                    if type(v) is nd and v.shape == u_shape:
                        u[...] = v
                    else:
                        _fit(v, u, "u")
                    if n_state:
                        v = out[1]
                        if type(v) is nd and v.shape == c_shape:
                            dxc[...] = v
                        else:
                            _fit(v, dxc, "dxc")
                    n_out = len(out)
                    if n_out == 3:
                        v = out[2]
                        if type(v) is nd and v.shape == a_shape:
                            aux[...] = v
                        else:
                            _fit(v, aux, "aux")
                    elif n_out == 2:
                        aux[...] = nan
                    else:
                        raise ValueError(f"the law returned {n_out} values, expected (u, dxc[, aux])")
                except BaseException as err:  # noqa: BLE001 - kept, the loop stops, reported after it
                    self._fail(err, u)
        else:
            compute = ctrl.compute

            def call():
                try:
                    uu, dd, aa = compute(buf.item(0), x, xc, r, model)
                    _fit(uu, u, "u")
                    if n_state:
                        _fit(dd, dxc, "dxc")
                    _fit(aa, aux, "aux")
                except BaseException as err:  # noqa: BLE001
                    self._fail(err, u)

        self._callback = _CALLBACK(call)  # kept alive as long as the flight is
        addr = ctypes.cast(self._callback, ctypes.c_void_p).value
        self.params = np.array([_address(addr), _address(self.buffer.ctypes.data), float(self.buffer.size)])



__all__ = ["GuardedLaw", "LawErrors", "PythonCall", "law_message", "python_call_kernel"]
