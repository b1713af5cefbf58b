"""The simulation engine: it advances time through a wired diagram of blocks.

One loop serves every flight. The blocks (:mod:`.blocks`) enter as compiled
first-class functions of fixed signatures (:mod:`fxtquad._jit`) with float64
parameter and state arrays, so the loop is compiled and cached on disk once for every
combination; the very same loop body runs uncompiled (:func:`_loop`) when a block is
plain Python. The engine knows no quadrotor: what each block computes is its own.

Step k (t_k = k dt; ``*_k`` held over the step)::

    r_k          = reference(t_k)
    y_k          = output(x_k)                         eq. 7 state (non-finite: status 3)
    env_k        = environment(k, t_k, y_k)            wind, force, torque; advances its state
    y_k         += [measure(x_k, plant(t_k, x_k, uin_k-))]   only if the flight has measurements
    ym_k         = sensor(k, t_k, y_k)                 what the controller sees (or y_k)
    u, dxc       = controller(t_k, ym_k, xc, r_k)      every ``ctrl_every`` steps, else held
    c_k          = update(k, t_k, u, sa)               the actuator's discrete state sa (a delay line;
                                                       c_k = u without one), once per step
    uin, dxa     = actuator(t_k, xa_k, c_k)            plant input [applied c_k, env_k]
    (x, xa)_k+1  = RK4 of (plant, actuator) over [t_k, t_k + dt], c_k and env_k held
    x_k+1        = project(x_k+1)                      only for plants that need it (a quaternion)
    xc           += ctrl_every * dt * dxc              after the last step of a control period

Scheduled changes (a rotor fault, a payload attached or released) are one event schedule by
step index (:func:`event_schedule`, from the blocks' :attr:`~fxtquad.blocks.Block.events`):
rows ``(step, target, index, value)``, sorted by step, applied at the boundary of their step
(before its reference) as ``params[index] = value`` on the engine's working copy of the target
block's parameters (:data:`E_PLANT`, :data:`E_ACTUATOR`). The loop never writes its callers' parameters; a call
that starts at step ``k0`` (a resumed one included) applies every row of a step <= ``k0`` first.

Plant measurements (``flags[F_MEAS]`` entries, 0 for most flights): outputs that depend on
the state derivative, such as an accelerometer's specific force. When a flight has them
the plant's right-hand side is evaluated once more per step, at ``x_k`` with the input
the actuator applies just before the new command (``uin_k-``: the held command, through
the actuator's states; the first step holds ``u0``), and the plant's measurement map appends
its outputs to y_k: the sensor and the controller then see ``Y_SIZE + flags[F_MEAS]``
entries, and they are logged as signals after the environment's.

Ideal blocks cost nothing: without an environment or a sensor those calls are
skipped; an actuator without state is called once per step (not per RK4 stage); a
plant whose state is the eq. 7 state skips its output map.

The loop stops early with a status: 1 when a state leaves its bound or goes
non-finite (including at t = 0), 2 when the controller returns a non-finite input,
3 when the plant's output map is not finite (e.g. an Euler-angle singularity).

A flight can also be flown in segments (:data:`MODE_PAUSE`, :data:`MODE_RESUME`; what
:class:`~.stepper.Stepper` does for a learning environment or a controller written in
Python): the loop returns :data:`STATUS_PAUSED` at a chosen control step, after the
environment and the sensor have been advanced for it and before the controller is called,
with its states (the actuator's discrete state included) written back and what it had computed for that step (reference, output,
environment, measurement) in a workspace vector; resumed, it continues from the controller
call of that step. The arithmetic of every step is the same as in one call.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import _Intrinsic
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from ..blocks import (ACTUATOR_FN, CONTROLLER_FN, DISCRETE_FN, MEASURE_FN, OPTIONS, OUTPUT_FN, PLANT_FN,
                      PROJECT_FN, REFERENCE_FN, first_step, jit_helper, kernel)
from ..layout import ENV_SIZE, INPUT_SIZE, STATE_SIZE
from ..lifeline import exit_refused
from ..metrics.online import accumulate

STATUS_COMPLETED = 0
STATUS_DIVERGED = 1
STATUS_CONTROL_NON_FINITE = 2
STATUS_OUTPUT_NON_FINITE = 3
#: A controller written in Python raised (or returned outputs of the wrong shape); set after the
#: loop, which stopped at that step (:mod:`.pycall`), never by compiled code.
STATUS_CONTROLLER_ERROR = 4
#: Returned by a loop in :data:`MODE_PAUSE` that stopped at its pause step (the flight goes on).
STATUS_PAUSED = -1

#: Bits of the loop's ``mode``: write the selected rows into the log arrays, and/or fold
#: them into the online metrics (:mod:`fxtquad.metrics.online`).
MODE_LOG = 1
MODE_METRICS = 2
#: With :data:`MODE_LOG`: write every selected row into row 0, so that it ends holding the
#: last one (what a status message quotes) and the arrays need a single row.
MODE_LAST = 4
#: Return :data:`STATUS_PAUSED` at step ``k_pause`` (a control step), before its controller call,
#: writing the states back into the initial-state arrays and the step's reference, output,
#: environment and measurement into the workspace ``ws`` (:func:`workspace_layout`).
MODE_PAUSE = 8
#: Start at step ``k0`` from the states in the initial-state arrays and the workspace a pause
#: left: with the controller call of step ``k0``.
MODE_RESUME = 16

#: Entries of the ``flags`` vector (``F_MEAS``: how many plant measurements follow y;
#: ``F_UPDATE``: the actuator has a discrete update).
F_OUTPUT, F_ENV, F_SENSOR, F_CTRL_EVERY, F_PROJECT, F_MEAS, F_UPDATE = range(7)
N_FLAGS = 7
#: Columns of an event schedule's rows, and its targets: whose parameters a row writes (the plant's
#: or the actuator's; the environment's and the sensor's own changes in time, gusts or a force
#: step, are functions of t_k their discrete kernels evaluate once per step).
EV_STEP, EV_TARGET, EV_INDEX, EV_VALUE = range(4)
EV_WIDTH = 4
E_PLANT, E_ACTUATOR = range(2)
#: Size of the eq. 7 state the controller sees, of the controller's command, and of
#: the environment's output (wind 3, force 3, torque 3).
Y_SIZE = STATE_SIZE
CMD_SIZE = INPUT_SIZE

_vec = types.float64[::1]
_ivec = types.int64[::1]
_mat = types.float64[:, ::1]
_LOOP_SIG = types.Tuple((types.int64, types.int64, types.int64, types.float64, types.int64))(
    PLANT_FN, OUTPUT_FN, PROJECT_FN, MEASURE_FN, ACTUATOR_FN, DISCRETE_FN, DISCRETE_FN, DISCRETE_FN, CONTROLLER_FN,
    REFERENCE_FN, _vec, _vec, _vec, _vec, _vec, _vec,
    _vec, _vec, _vec, _vec, _vec, _vec, _vec, _vec, _mat, _ivec, types.float64, types.int64, types.int64,
    _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, types.int64, _vec, _vec, _vec, types.int64, types.int64, _vec, _vec)

#: Largest continuous state (plant + actuator) the loop accepts.
MAX_STATE_SIZE = 1024
# The RK4 stage sums read k1..k3 right after the plant wrote them with scalar stores.
# Left alone, LLVM vectorises those loops, and its 32-byte loads cannot be forwarded
# from the pending 8-byte stores: a stall of ~8% of a step. Indexing through this
# constant keeps the loops element by element (same arithmetic, same bits).
_ORDER = np.arange(MAX_STATE_SIZE, dtype=np.int64)

#: Workspace entries before the step's vectors: the log row and the next step to log.
W_ROW, W_NEXT_LOG = 0, 1
#: Number of kernel arguments of the loop (plant, output, projection, measurement, actuator,
#: actuator update, environment, sensor, controller, reference).
N_KERNELS = 10


def workspace_layout(ref_size: int, n_meas: int = 0) -> dict:
    """Offsets of the vectors in a pause workspace: reference r, output y, environment env, measurement ym.

    ``n_meas``: the flight's plant measurements (``flags[F_MEAS]``), which follow the eq. 7
    state in y and ym. Returns a dict name -> (start, stop) and ``"size"`` -> the workspace length.
    """
    out, start = {}, 2
    ny = Y_SIZE + n_meas
    for name, width in (("r", ref_size), ("y", ny), ("env", ENV_SIZE), ("ym", ny)):
        out[name] = (start, start + width)
        start += width
    out["size"] = start
    return out


# --- calling a block: its compiled body, directly --------------------------------------------
def _call_codegen(context, builder, sig, args):
    """Call the first-class function ``args[0]`` through its compiled body (numba's calling convention)."""
    fn_type = sig.args[0]
    fsig = fn_type.signature
    fn = cgutils.create_struct_proxy(fn_type)(context, builder, value=args[0])
    given = cgutils.unpack_tuple(builder, args[1])  # the star arguments, cast to the kernel's own types
    values = [context.cast(builder, v, ty, to) for v, ty, to in zip(given, sig.args[1], fsig.args, strict=True)]
    ptr = builder.bitcast(fn.jit_addr, context.call_conv.get_function_type(fsig.return_type, fsig.args).as_pointer())
    status, res = context.call_conv.call_function(builder, ptr, fsig.return_type, fsig.args, values)
    with cgutils.if_unlikely(builder, status.is_error):
        context.call_conv.return_status_propagate(builder, status)
    return res


def _call_typer(typingctx, fn, *args):
    """``call(fn, *args)``: typed as ``fn``'s own signature (the arguments cast to it)."""
    if not isinstance(fn, types.FunctionType) or len(args) != len(fn.signature.args):
        return None
    return fn.signature.return_type(fn, types.StarArgTuple(args)), _call_codegen


class _Call(_Intrinsic):
    """``call(fn, *args)``: ``fn(*args)``, in Python too (the uncompiled loop).

    Compiled, a block kernel passed as a first-class function is called through its compiled
    body only. Numba's own call of a first-class function also compiles, at every call site, a
    call through the kernel's C wrapper and a look-up of its address in Python with the GIL
    held, for a function value without a compiled body: 18 call sites in the loop, a fifth of
    its code, and never taken (every block is a compiled kernel; :func:`has_body`). The
    call itself, its arguments and what it computes are the same.
    """

    def __call__(self, fn, *args):
        return fn(*args)


call = _Call("call", _call_typer)
call._register()


def _jit_ok_codegen(context, builder, sig, args):
    fn = cgutils.create_struct_proxy(sig.args[0])(context, builder, value=args[0])
    return builder.not_(cgutils.is_null(builder, fn.jit_addr))


def _has_body_typer(typingctx, fn):
    if not isinstance(fn, types.FunctionType):
        return None
    return types.boolean(fn), _jit_ok_codegen


class _HasBody(_Intrinsic):
    """``has_body(fn)``: whether the first-class function ``fn`` has a compiled body (what :data:`call`
    calls); True in Python."""

    def __call__(self, fn):
        return True


has_body = _HasBody("has_body", _has_body_typer)
has_body._register()


def _view_codegen(context, builder, sig, args):
    """The array ``buf[start:start + n]``, built directly: no slice clamping (the caller checked the bounds)."""
    aryty = sig.args[0]
    buf = context.make_array(aryty)(context, builder, value=args[0])
    out = context.make_array(sig.return_type)(context, builder)
    itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(aryty.dtype)))
    populate_array(out, data=builder.gep(buf.data, [args[1]]), shape=[args[2]], strides=[itemsize],
                   itemsize=itemsize, meminfo=buf.meminfo, parent=None)
    return out._getvalue()


def _view_typer(typingctx, buf, start, n):
    if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"):
        return None
    return buf(buf, types.intp, types.intp), _view_codegen


class _View(_Intrinsic):
    """``view(buf, start, n)``: ``buf[start:start + n]`` of a 1-d contiguous array, for ``0 <= start``,
    ``start + n <= len(buf)`` (in Python too). Compiled without the bounds clamping of a slice: the
    loop cuts some thirty vectors out of its work vector once per call, and each slice's clamping
    was code to compile, not time to run."""

    def __call__(self, buf, start, n):
        return buf[start:start + n]


view = _View("view", _view_typer)
view._register()


# --- the loop's data movement, compiled apart (the loop's own compilation is the longest of a first flight)
def _copy_states(x, xa, xc, se, ss, sa, x_to, xa_to, xc_to, se_to, ss_to, sa_to):
    """Copy the six state vectors into the six ``*_to`` vectors (same lengths)."""
    for i in range(x.shape[0]):
        x_to[i] = x[i]
    for i in range(xa.shape[0]):
        xa_to[i] = xa[i]
    for i in range(xc.shape[0]):
        xc_to[i] = xc[i]
    for i in range(se.shape[0]):
        se_to[i] = se[i]
    for i in range(ss.shape[0]):
        ss_to[i] = ss[i]
    for i in range(sa.shape[0]):
        sa_to[i] = sa[i]


def _pause_into(ws, r, y, ym, env):
    """Save a paused step's reference, output (and measurements), sensor output and environment into ``ws``."""
    w_y = 2 + r.shape[0]
    ny = ym.shape[0]
    for i in range(r.shape[0]):
        ws[2 + i] = r[i]
    for i in range(ny):  # the output (the plant state when it is the output) and the measurements
        ws[w_y + i] = y[i]
        ws[w_y + ny + ENV_SIZE + i] = ym[i]
    for i in range(ENV_SIZE):
        ws[w_y + ny + i] = env[i]


def _resume_from(ws, r, yb, ye, ym, mv, env, uin):
    """Read back what :func:`_pause_into` saved (and the environment into the plant input ``uin``)."""
    w_y = 2 + r.shape[0]
    ny = ym.shape[0]
    for i in range(r.shape[0]):
        r[i] = ws[2 + i]
    for i in range(Y_SIZE):
        yb[i] = ws[w_y + i]
    for i in range(ny):
        ye[i] = ws[w_y + i]
        ym[i] = ws[w_y + ny + ENV_SIZE + i]
    for i in range(mv.shape[0]):
        mv[i] = ye[Y_SIZE + i]
    for i in range(ENV_SIZE):
        env[i] = ws[w_y + ny + i]
        uin[CMD_SIZE + i] = env[i]


def _apply_events(sched, e, k, pp, pa):
    """Apply the rows of the event schedule ``sched`` from row ``e`` on whose step is <= ``k``; the next row."""
    n = sched.shape[0]
    while e < n and sched[e, EV_STEP] <= k:
        i = int(sched[e, EV_INDEX])
        if int(sched[e, EV_TARGET]) == E_PLANT:
            pp[i] = sched[e, EV_VALUE]
        else:
            pa[i] = sched[e, EV_VALUE]
        e += 1
    return e


def _event_targets(sched):
    """Bit ``1 << target`` set for each target an event schedule writes (:data:`E_PLANT`, :data:`E_ACTUATOR`)."""
    mask = 0
    for e in range(sched.shape[0]):
        mask |= 1 << int(sched[e, EV_TARGET])
    return mask


def _copy_into(a, b):
    """``b[:] = a`` (same lengths)."""
    for i in range(a.shape[0]):
        b[i] = a[i]


def _check_start(x, xc, bounds, na):
    """``(status, fail_index, fail_value)`` at t = 0: a state that starts outside its box has diverged."""
    nx = x.shape[0]
    for i in range(nx):
        if not math.isfinite(x[i]) or abs(x[i]) > bounds[i]:
            return 1, i, x[i]
    for i in range(xc.shape[0]):
        if not math.isfinite(xc[i]) or abs(xc[i]) > bounds[nx + na]:
            return 1, nx + na + i, xc[i]
    return 0, -1, math.nan


copy_states = kernel(_copy_states, types.void(*[_vec] * 12), _nrt=False, **OPTIONS)
apply_events = kernel(_apply_events, types.int64(_mat, types.int64, types.int64, _vec, _vec), _nrt=False, **OPTIONS)
event_targets = kernel(_event_targets, types.int64(_mat), _nrt=False, **OPTIONS)
copy_into = kernel(_copy_into, types.void(_vec, _vec), _nrt=False, **OPTIONS)
pause_into = kernel(_pause_into, types.void(*[_vec] * 5), _nrt=False, **OPTIONS)
check_start = kernel(_check_start, types.Tuple((types.int64, types.int64, types.float64))(_vec, _vec, _vec, types.int64),
                     _nrt=False, **OPTIONS)
resume_from = kernel(_resume_from, types.void(*[_vec] * 8), _nrt=False, **OPTIONS)


@jit_helper
def targeted_size(targets, pp, pa):
    """Total length of the parameter vectors an event schedule writes (its :func:`event_targets` ``targets``):
    the loop's working copies of them."""
    return (pp.shape[0] if targets & (1 << E_PLANT) else 0) + (pa.shape[0] if targets & (1 << E_ACTUATOR) else 0)


@jit_helper
def work_size(nx, na, nc, n_se, n_ss, n_sa, ref_size, n_aux, n_sig, n_evp, flags):
    """Length of the loop's working vector ``work`` for these state, reference, aux and signal sizes, the
    size of the parameters the events write (:func:`targeted_size`) and ``flags``."""
    n_meas = flags[F_MEAS]
    ny = Y_SIZE + n_meas
    n_asig = n_sig - (ENV_SIZE if flags[F_ENV] != 0 else 0) - n_meas - (ny if flags[F_SENSOR] != 0 else 0)
    n_dx = (nx + na) if n_meas > 0 else 0
    return (6 * nx + 6 * na + 2 * nc + n_se + n_ss + n_sa + ref_size + 3 * CMD_SIZE + n_aux + 2 * ENV_SIZE + Y_SIZE
            + 2 * ny + 2 * n_asig + n_meas + n_dx + n_evp)


def _loop(plant, output, project, measure, actuator, update, environment, sensor, ctrl, ref,
          pp, pa, pe, ps, pc, pr,
          x0, xa0, xc0, se0, ss0, sa0, u0, bounds, sched, flags, dt, n_steps, log_every,
          T, X, R, U, XC, A, S, XP, mode, mp, ev, acc, k0, k_pause, ws, work):
    """Fly the steps, logging into the given arrays (rows of ``n_steps // log_every + 2``).

    The rows are step 0, every ``log_every``-th step, the last step and the failing
    one. ``mode`` (:data:`MODE_LOG`, :data:`MODE_METRICS`) says whether they are written
    into the arrays (which otherwise may have no rows, but give the column counts) and/or
    folded into the metric accumulator ``acc`` with the metric parameters ``mp`` and event
    times ``ev`` (:func:`fxtquad.metrics.online.accumulate`).

    ``bounds`` holds one bound per plant state, then per actuator state, then the
    controller-state bound. ``X`` logs the eq. 7 state y (the plant output), ``XP``
    the plant state itself (zero columns when it is y). ``S`` logs the signals: the
    actuator's, then the environment's (if any), then the plant's measurements (if any),
    then the sensor's (if any). ``u0`` is the command held before the first step (read
    only for the measurements). ``sa0`` is the actuator's initial discrete state (advanced by
    ``update`` once per step when ``flags[F_UPDATE]``), ``sched`` the event schedule
    (:func:`event_schedule`; ``(0, EV_WIDTH)`` without events).

    ``k0`` is the first step (0 unless resuming), ``k_pause`` the step to pause at and
    ``ws`` the pause workspace (:func:`workspace_layout`; unused, may be empty, unless the
    mode has :data:`MODE_PAUSE` or :data:`MODE_RESUME`). ``work`` is the loop's working memory, at
    least :func:`work_size` entries (its contents are not read: the loop allocates nothing, so it
    compiles without numba's reference-counting runtime).

    Returns ``(status, k, fail_index, fail_value, rows)``: steps flown, the index and
    value that failed (plant states, then actuator states, then controller states;
    -1 and nan if none), and the number of logged rows.
    """
    nx = x0.shape[0]
    na = xa0.shape[0]
    nc = xc0.shape[0]
    ref_size = R.shape[1]
    n_aux = A.shape[1]
    n_sig = S.shape[1]
    n_xp = XP.shape[1]
    log_rows = (mode & MODE_LOG) != 0
    last_only = (mode & MODE_LAST) != 0
    fold = (mode & MODE_METRICS) != 0
    pause = (mode & MODE_PAUSE) != 0
    resume = (mode & MODE_RESUME) != 0
    has_output = flags[F_OUTPUT] != 0
    has_env = flags[F_ENV] != 0
    has_sensor = flags[F_SENSOR] != 0
    has_project = flags[F_PROJECT] != 0
    n_meas = flags[F_MEAS]
    has_meas = n_meas > 0
    ny = Y_SIZE + n_meas  # what the sensor and the controller see
    ctrl_every = flags[F_CTRL_EVERY]
    n_asig = n_sig - (ENV_SIZE if has_env else 0) - n_meas - (ny if has_sensor else 0)
    n_se = se0.shape[0]
    n_ss = ss0.shape[0]
    n_dxm = nx if has_meas else 0
    n_dxam = na if has_meas else 0
    has_update = flags[F_UPDATE] != 0
    n_sa = sa0.shape[0]
    n_ev = sched.shape[0]
    # every working vector of the call is a slice of the caller's one vector: a paused flight flies
    # short segments, and two dozen small allocations per call cost more than a few of its steps
    targets = event_targets(sched)
    n_work = work_size(nx, na, nc, n_se, n_ss, n_sa, ref_size, n_aux, n_sig, targeted_size(targets, pp, pa), flags)
    if nx + na > MAX_STATE_SIZE or work.shape[0] < n_work or n_asig < 0:
        raise ValueError("continuous state larger than engine.MAX_STATE_SIZE, work shorter than engine.work_size, "
                         "or fewer signals than the flags say")
    if not (has_body(plant) and has_body(output) and has_body(project) and has_body(measure) and has_body(actuator)
            and has_body(update) and has_body(environment) and has_body(sensor) and has_body(ctrl) and has_body(ref)):
        raise ValueError("a block kernel without a compiled body (a numba-compiled kernel of its signature)")
    buf = work
    for i in range(n_work):
        buf[i] = 0.0
    o = 0
    x = view(buf, o, nx)
    o += nx
    xa = view(buf, o, na)
    o += na
    xc = view(buf, o, nc)
    o += nc
    se = view(buf, o, n_se)
    o += n_se
    ss = view(buf, o, n_ss)
    o += n_ss
    sa = view(buf, o, n_sa)
    o += n_sa
    copy_states(x0, xa0, xc0, se0, ss0, sa0, x, xa, xc, se, ss, sa)
    # the parameters the events write: working copies (the caller's are never written)
    if targets & (1 << E_PLANT):
        w = view(buf, o, pp.shape[0])
        o += pp.shape[0]
        copy_into(pp, w)
        pp = w
    if targets & (1 << E_ACTUATOR):
        w = view(buf, o, pa.shape[0])
        o += pa.shape[0]
        copy_into(pa, w)
        pa = w
    r = view(buf, o, ref_size)
    o += ref_size
    u = view(buf, o, CMD_SIZE)
    o += CMD_SIZE
    ud = view(buf, o, CMD_SIZE)  # the actuator's command over the step: u through its discrete update
    o += CMD_SIZE
    cmd = u
    if has_update:
        cmd = ud
    dxc = view(buf, o, nc)
    o += nc
    aux = view(buf, o, n_aux)
    o += n_aux
    uin = view(buf, o, CMD_SIZE + ENV_SIZE)
    o += CMD_SIZE + ENV_SIZE
    env = view(buf, o, ENV_SIZE)
    o += ENV_SIZE
    yb = view(buf, o, Y_SIZE)
    o += Y_SIZE
    ym = view(buf, o, ny)
    o += ny
    sig = view(buf, o, n_asig)
    o += n_asig
    sig_t = view(buf, o, n_asig)
    o += n_asig
    ye = view(buf, o, ny)  # y and the plant's measurements
    o += ny
    mv = view(buf, o, n_meas)
    o += n_meas
    dxm = view(buf, o, n_dxm)
    o += n_dxm
    dxam = view(buf, o, n_dxam)
    o += n_dxam
    if has_meas:
        for i in range(CMD_SIZE):
            u[i] = u0[i]
            ud[i] = u0[i]  # a delay line starts full of u0
    k1 = view(buf, o, nx)
    o += nx
    k2 = view(buf, o, nx)
    o += nx
    k3 = view(buf, o, nx)
    o += nx
    k4 = view(buf, o, nx)
    o += nx
    xs = view(buf, o, nx)
    o += nx
    a1 = view(buf, o, na)
    o += na
    a2 = view(buf, o, na)
    o += na
    a3 = view(buf, o, na)
    o += na
    a4 = view(buf, o, na)
    o += na
    xas = view(buf, o, na)
    xc_bound = bounds[nx + na]
    e = apply_events(sched, 0, k0, pp, pa)  # every change of a step up to k0 (resumed: again, on new copies)
    status, fail_index, fail_value = check_start(x, xc, bounds, na)
    row = 0
    k = k0
    next_log = 0  # the next multiple of log_every (no integer division per step)
    phase = 0  # steps since the last controller update (pauses and resumptions are at control steps)
    if resume:
        row = int(ws[W_ROW])
        next_log = int(ws[W_NEXT_LOG])
        resume_from(ws, r, yb, ye, ym, mv, env, uin)
    dtc = ctrl_every * dt
    half = 0.5 * dt
    sixth = dt / 6.0
    finite_u = True
    while True:
        t = k * dt
        if e < n_ev and sched[e, EV_STEP] <= k:  # the step's scheduled changes, at its boundary
            e = apply_events(sched, e, k, pp, pa)
        y = x
        if has_output:
            y = yb
        if has_meas:
            y = ye
        yc = y
        if has_sensor:
            yc = ym
        if not (resume and k == k0):  # resumed: this step's top was computed before the pause
            call(ref, t, pr, r)
            if has_output:
                call(output, x, pp, yb)
                for i in range(Y_SIZE):
                    if not math.isfinite(yb[i]):
                        if status == 0:
                            status = 3
                            fail_index = i
                            fail_value = yb[i]
            if has_env:
                call(environment, k, t, y, pe, se, env)
                for i in range(ENV_SIZE):
                    uin[CMD_SIZE + i] = env[i]
            if has_meas:
                # the derivative at t_k under the input applied just before the new command
                call(actuator, t, xa, cmd, pa, uin, dxam, sig_t)
                call(plant, t, x, uin, pp, dxm)
                call(measure, x, dxm, pp, mv)
                for i in range(Y_SIZE):
                    ye[i] = x[i] if not has_output else yb[i]
                for i in range(n_meas):
                    ye[Y_SIZE + i] = mv[i]
            if has_sensor:
                call(sensor, k, t, y, ps, ss, ym)
            if pause and k == k_pause and phase == 0 and status == 0:
                ws[W_ROW] = row
                ws[W_NEXT_LOG] = next_log
                pause_into(ws, r, y, ym, env)
                status = -1
                break
        if phase == 0 and status != 3:
            call(ctrl, t, yc, xc, r, pc, u, dxc, aux)
            for i in range(CMD_SIZE):
                if not math.isfinite(u[i]):
                    finite_u = False
        if has_update:  # once per step: the actuator's discrete state (a delay line) takes the command
            call(update, k, t, u, pa, sa, ud)
        call(actuator, t, xa, cmd, pa, uin, a1, sig)
        if k == next_log or k == n_steps or not finite_u or status != 0:
            if k == next_log:
                next_log += log_every
            if log_rows:  # written here, not by a called kernel: a call with two dozen arrays per row is slow
                lr = 0 if last_only else row  # last_only: row 0 ends holding the last row
                T[lr, 0] = t
                for i in range(Y_SIZE):
                    X[lr, i] = y[i]
                for i in range(n_xp):
                    XP[lr, i] = x[i]
                for i in range(ref_size):
                    R[lr, i] = r[i]
                for i in range(CMD_SIZE):
                    U[lr, i] = u[i]
                for i in range(n_aux):
                    A[lr, i] = aux[i]
                for i in range(nc):
                    XC[lr, i] = xc[i]
                for i in range(n_asig):
                    S[lr, i] = sig[i]
                j = n_asig
                if has_env:
                    for i in range(ENV_SIZE):
                        S[lr, j + i] = env[i]
                    j += ENV_SIZE
                if has_meas:
                    for i in range(n_meas):
                        S[lr, j + i] = mv[i]
                    j += n_meas
                if has_sensor:
                    for i in range(ny):
                        S[lr, j + i] = ym[i]
            if fold:
                accumulate(t, y, r, u, aux, sig, mp, ev, acc)
            row += 1
        if status != 0:
            break
        if not finite_u:
            status = 2
            break
        if k == n_steps:
            break
        # RK4 of plant and actuator together, command and environment held over the step
        call(plant, t, x, uin, pp, k1)
        for j in range(nx):
            i = _ORDER[j]  # element by element on purpose (see _ORDER)
            xs[i] = x[i] + half * k1[i]
        if na > 0:
            for i in range(na):
                xas[i] = xa[i] + half * a1[i]
            call(actuator, t + half, xas, cmd, pa, uin, a2, sig_t)
        call(plant, t + half, xs, uin, pp, k2)
        for j in range(nx):
            i = _ORDER[j]
            xs[i] = x[i] + half * k2[i]
        if na > 0:
            for i in range(na):
                xas[i] = xa[i] + half * a2[i]
            call(actuator, t + half, xas, cmd, pa, uin, a3, sig_t)
        call(plant, t + half, xs, uin, pp, k3)
        for j in range(nx):
            i = _ORDER[j]
            xs[i] = x[i] + dt * k3[i]
        if na > 0:
            for i in range(na):
                xas[i] = xa[i] + dt * a3[i]
            call(actuator, t + dt, xas, cmd, pa, uin, a4, sig_t)
        call(plant, t + dt, xs, uin, pp, k4)
        k += 1
        # update, with the divergence check fused in: plant state first (the rest of x
        # is never used once a state failed), then actuator and controller state
        for i in range(nx):
            v = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            x[i] = v
            if not math.isfinite(v) or abs(v) > bounds[i]:
                status = 1
                fail_index = i
                fail_value = v
                break
        if has_project and status == 0:
            call(project, x, pp)
        for i in range(na):
            v = xa[i] + sixth * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
            xa[i] = v
            if status == 0 and (not math.isfinite(v) or abs(v) > bounds[nx + i]):
                status = 1
                fail_index = nx + i
                fail_value = v
        phase += 1
        if phase == ctrl_every:
            phase = 0
            for i in range(nc):
                v = xc[i] + dtc * dxc[i]
                xc[i] = v
                if status == 0 and (not math.isfinite(v) or abs(v) > xc_bound):
                    status = 1
                    fail_index = nx + na + i
                    fail_value = v
        if status != 0:
            break
    if pause:  # the states go back to the caller, to resume from (or to read at the end)
        copy_states(x, xa, xc, se, ss, sa, x0, xa0, xc0, se0, ss0, sa0)
    return status, k, fail_index, fail_value, row


# no allocation inside: compiled without the reference-counting runtime (no count updates of the
# arrays it reassigns at every step, and a third less code to compile)
run_loop = kernel(_loop, _LOOP_SIG, _nrt=False, **OPTIONS)

# --- the lean entry: kernels as addresses ---------------------------------------------
# Passing a kernel to compiled code as a first-class function makes numba look up its
# address in Python at every call (~4-10 us per kernel argument, nine per call): most of the
# cost of a short segment of flight. The lean entries take the addresses once looked up
# (:func:`kernel_addresses`) in one int64 vector and rebuild the function values inside
# compiled code; the loop they call is the same compiled loop.

#: The signatures of the block kernels of a loop call, in its argument order.
BLOCK_FN_TYPES = _LOOP_SIG.args[:N_KERNELS]


def _function_at(fn_type):
    """An intrinsic ``at(c_addr, jit_addr)``: the first-class function of ``fn_type`` at those addresses.

    ``c_addr`` is the kernel's C wrapper and ``jit_addr`` its compiled body (numba's calling
    convention; what a dispatcher argument unboxes to), both from :func:`kernel_addresses`.
    """

    @intrinsic
    def at(typingctx, c_addr, jit_addr):
        def codegen(context, builder, sig, args):
            fn = cgutils.create_struct_proxy(fn_type)(context, builder)
            ptr = context.get_value_type(types.voidptr)
            fn.c_addr = builder.inttoptr(args[0], ptr)
            fn.py_addr = ir.Constant(ptr, None)
            fn.jit_addr = builder.inttoptr(args[1], ptr)
            return fn._getvalue()

        return fn_type(types.int64, types.int64), codegen

    return at


(_PLANT_AT, _OUTPUT_AT, _PROJECT_AT, _MEASURE_AT, _ACTUATOR_AT, _DISCRETE_AT, _CONTROLLER_AT,
 _REFERENCE_AT) = (_function_at(t) for t in (PLANT_FN, OUTPUT_FN, PROJECT_FN, MEASURE_FN, ACTUATOR_FN, DISCRETE_FN,
                                             CONTROLLER_FN, REFERENCE_FN))
#: Where the controller's two addresses are in a :func:`kernel_addresses` vector.
CONTROLLER_ADDRESS = 2 * BLOCK_FN_TYPES.index(CONTROLLER_FN)
#: ``controller_at(c_addr, jit_addr)`` in compiled code: the controller kernel at those addresses
#: (``fns[CONTROLLER_ADDRESS]``, ``fns[CONTROLLER_ADDRESS + 1]``), for a caller that calls it itself.
controller_at = _CONTROLLER_AT


def kernel_addresses(dispatchers) -> np.ndarray:
    """The compiled block kernels of a flight (``Flight.kernels()``) as the lean entries take them.

    Returns
    -------
    (2 N_KERNELS,) int64 ndarray
        C-wrapper and compiled-body address of each kernel, in the loop's argument order. The
        dispatchers must stay alive while the addresses are used (a kernel's dispatcher lives
        as long as its :class:`~fxtquad._jit.Kernel`).
    """
    from numba.experimental.function_type import _get_jit_address, _get_wrapper_address

    out = np.zeros(2 * N_KERNELS, dtype=np.int64)
    for i, (d, fn_type) in enumerate(zip(dispatchers, BLOCK_FN_TYPES, strict=True)):
        out[2 * i] = _get_wrapper_address(d, fn_type.signature)
        out[2 * i + 1] = _get_jit_address(d, fn_type.signature)
    return out


def _loop_at(fns, pp, pa, pe, ps, pc, pr, x0, xa0, xc0, se0, ss0, sa0, u0, bounds, sched, flags, dt, n_steps,
             log_every, T, X, R, U, XC, A, S, XP, mode, mp, ev, acc, k0, k_pause, ws, work):
    """:func:`_loop` with its kernels given as :func:`kernel_addresses` ``fns``."""
    return run_loop(_PLANT_AT(fns[0], fns[1]), _OUTPUT_AT(fns[2], fns[3]), _PROJECT_AT(fns[4], fns[5]),
                    _MEASURE_AT(fns[6], fns[7]), _ACTUATOR_AT(fns[8], fns[9]), _DISCRETE_AT(fns[10], fns[11]),
                    _DISCRETE_AT(fns[12], fns[13]), _DISCRETE_AT(fns[14], fns[15]), _CONTROLLER_AT(fns[16], fns[17]),
                    _REFERENCE_AT(fns[18], fns[19]), pp, pa, pe, ps, pc, pr, x0, xa0, xc0, se0, ss0, sa0, u0, bounds,
                    sched, flags, dt, n_steps, log_every, T, X, R, U, XC, A, S, XP, mode, mp, ev, acc, k0, k_pause, ws,
                    work)


#: :data:`run_loop` with the kernels as one address vector (``_LOOP_SIG`` otherwise).
run_loop_at = kernel(_loop_at, _LOOP_SIG.return_type(_ivec, *_LOOP_SIG.args[N_KERNELS:]), _nrt=False, **OPTIONS)


class LoopOutput(NamedTuple):
    """What :func:`run` returns; the arrays hold the logged rows only."""

    status: int
    steps: int
    fail_index: int
    fail_value: float
    T: np.ndarray
    X: np.ndarray  # the eq. 7 state (plant output), (rows, 12)
    R: np.ndarray
    U: np.ndarray
    XC: np.ndarray
    A: np.ndarray
    S: np.ndarray
    XP: np.ndarray  # the plant state, (rows, nx); (rows, 0) when it is the eq. 7 state
    error: str = ""  # STATUS_CONTROLLER_ERROR: the law's exception, one line ("ZeroDivisionError: ...")


_NONE = np.zeros(0)


class LoopArgs(NamedTuple):
    """The loop's arguments after its kernels, by name (:func:`_loop` says what each is).

    Built by :func:`loop_args`, for every caller of the loop (:func:`run`, the
    :class:`~.stepper.Stepper`); the batch stacks the per-flight ones (:func:`flight_arrays`).
    """

    pp: np.ndarray
    pa: np.ndarray
    pe: np.ndarray
    ps: np.ndarray
    pc: np.ndarray
    pr: np.ndarray
    x0: np.ndarray
    xa0: np.ndarray
    xc0: np.ndarray
    se0: np.ndarray
    ss0: np.ndarray
    sa0: np.ndarray
    u0: np.ndarray
    bounds: np.ndarray
    sched: np.ndarray
    flags: np.ndarray
    dt: float
    n_steps: int
    log_every: int
    T: np.ndarray
    X: np.ndarray
    R: np.ndarray
    U: np.ndarray
    XC: np.ndarray
    A: np.ndarray
    S: np.ndarray
    XP: np.ndarray
    mode: int
    mp: np.ndarray
    ev: np.ndarray
    acc: np.ndarray
    k0: int
    k_pause: int
    ws: np.ndarray
    work: np.ndarray


def flight_arrays(flight) -> tuple:
    """A flight's own arrays, in the loop's order: the six blocks' parameters (plant, actuator,
    environment, sensor, controller, reference), the six initial states (plant, actuator, controller,
    environment, sensor, the actuator's discrete state), the first command, the bounds and the event
    schedule (:func:`event_schedule`)."""
    f = flight
    return (f.plant.params, f.actuator.params, f.environment.params, f.sensor.params, f.controller_params,
            f.reference.params, f.x0, f.actuator.state, f.xc0, f.environment.state, f.sensor.state,
            f.actuator.discrete, f.u0, f.bounds, event_schedule(f))


def event_schedule(flight) -> np.ndarray:
    """The flight's scheduled changes by step index: the events of its plant and its actuator.

    Returns
    -------
    (n, EV_WIDTH) ndarray
        Rows ``(step, target, index, value)``, sorted by step (a block's own order kept within a
        step, plant first): from step ``step`` on (:func:`~fxtquad.blocks.first_step` of the
        event's time), ``params[index] = value`` for the target block (:data:`E_PLANT`, :data:`E_ACTUATOR`).

    Raises
    ------
    ValueError
        An event that names an index outside its block's parameters.
    """
    f = flight
    rows = []
    for block in (f.environment, f.sensor):
        if block.events:
            raise ValueError(f"{block.name}: events are for the plant and the actuator (the environment and the "
                             "sensor change in time through their own once-per-step kernels)")
    for target, block in ((E_PLANT, f.plant), (E_ACTUATOR, f.actuator)):
        for time, index, value in block.events:
            if not 0 <= int(index) < block.params.shape[0]:
                raise ValueError(f"{block.name}: an event writes parameter {index} of {block.params.shape[0]}")
            rows.append((float(first_step(time, f.dt)), float(target), float(index), float(value)))
    rows.sort(key=lambda row: row[EV_STEP])
    return np.array(rows, dtype=float).reshape(-1, EV_WIDTH)


def log_widths(flight) -> tuple:
    """Column counts of the loop's eight log arrays ``T, X, R, U, XC, A, S, XP`` for ``flight``."""
    f = flight
    n_xp = 0 if f.plant.state_is_output else f.x0.shape[0]
    return (1, Y_SIZE, f.ref_size, CMD_SIZE, f.xc0.shape[0], f.aux_size, len(f.signal_names), n_xp)


def loop_args(flight, n_steps: int, log_every: int, logs, metrics=None, *, mode: int = MODE_LOG, k0: int = 0,
              k_pause: int = -1, ws=_NONE, arrays=None, work=None) -> LoopArgs:
    """The :class:`LoopArgs` of a flight.

    Parameters
    ----------
    flight : Flight
    n_steps, log_every : int
    logs : sequence of 8 ndarray
        ``T, X, R, U, XC, A, S, XP`` (:func:`allocate_log` of :func:`log_widths`).
    metrics : tuple, optional
        ``(mp, ev, acc)``: the online metrics (:data:`MODE_METRICS` is added to ``mode``).
    mode, k0, k_pause, ws
        As :func:`_loop` takes them.
    arrays : tuple, optional
        The flight's arrays (:func:`flight_arrays` order) when the caller keeps its own copies
        (a flight flown in segments); default the flight's.
    work : ndarray, optional
        The working vector (default: a new one, :func:`work_vector`).
    """
    f = flight
    mp, ev, acc = metrics if metrics is not None else (_NONE, _NONE, _NONE)
    return LoopArgs(*(arrays if arrays is not None else flight_arrays(f)), f.flags, f.dt, int(n_steps),
                    int(log_every), *logs, mode | (MODE_METRICS if metrics is not None else 0), mp, ev, acc, int(k0),
                    int(k_pause), ws, work if work is not None else work_vector(f))


def allocate_log(n_steps: int, log_every: int, widths):
    """Log arrays of the given column counts, ``n_steps // log_every + 2`` rows each, from one buffer.

    One large allocation lets the OS back it with huge pages (numpy asks for them),
    which halves the cost of first touching tens of megabytes of log.
    """
    n_log = n_steps // log_every + 2
    buf = np.empty(n_log * sum(widths))
    out, start = [], 0
    for w in widths:
        out.append(buf[start:start + n_log * w].reshape(n_log, w))
        start += n_log * w
    return out


def work_vector(flight) -> np.ndarray:
    """A working vector for the loop flying ``flight`` (:func:`work_size` entries)."""
    f = flight
    n_evp = targeted_size.py_func(event_targets(event_schedule(f)), f.plant.params, f.actuator.params)
    return np.empty(work_size.py_func(f.x0.shape[0], f.actuator.state.shape[0], f.xc0.shape[0],
                                      f.environment.state.shape[0], f.sensor.state.shape[0],
                                      f.actuator.discrete.shape[0], f.ref_size, f.aux_size, len(f.signal_names),
                                      n_evp, f.flags))


def run(flight, n_steps: int, log_every: int, compiled: bool = True, metrics=None) -> LoopOutput:
    """Allocate the log and fly a wired :class:`~.flight.Flight`.

    ``compiled=False`` runs the very same loop body uncompiled, with every block's
    Python twin (``kernel.py_func``) or plain Python callables of the same signatures.
    ``metrics = (mp, ev, acc)`` also folds the logged rows into the online metric
    accumulator ``acc`` (:mod:`fxtquad.metrics.online`), in place.
    """
    f = flight
    logs = allocate_log(n_steps, log_every, log_widths(f))
    loop = run_loop if compiled else _loop
    kernels = f.kernels(compiled, loop=run_loop)
    guard = exit_refused("the controller") if f.callback is not None else nullcontext()  # a Python law's os._exit
    with guard:
        status, k, fail_index, fail_value, rows = loop(*kernels, *loop_args(f, n_steps, log_every, logs, metrics))
    error = f.callback.outcome() if f.callback is not None else ""  # a Python law's failure, now the loop is out
    if error:
        status = STATUS_CONTROLLER_ERROR
    t, x, r, u, xc, a, s, xp = (arr[:rows] for arr in logs)
    return LoopOutput(int(status), int(k), int(fail_index), float(fail_value), t[:, 0], x, r, u, xc, a, s, xp, error)
