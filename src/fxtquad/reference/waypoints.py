"""Waypoint reference: a CSV of ``t, x, y, z, yaw`` through a smooth quintic spline.

Each channel is a quintic B-spline through the points (``scipy``), clamped with
zero velocity and acceleration at both ends, so the vehicle starts and stops at
rest and jerk and snap stay bounded. The spline is stored as piecewise-polynomial
coefficients and evaluated analytically (with derivatives) inside the compiled
kernel. Before the first and after the last time the reference holds the end
point with zero derivatives.

With ``interpolation = "local"`` the points are instead split at steps (a change faster than
:data:`JUMP_SPEED` in any position channel: the piece before it holds its value) and at holds (no
change), and each run between them is its own not-a-knot spline through its points (quintic
from 6 points, cubic from 4, else straight lines): a sampled stream (a logged setpoint, with
steps and holds) played back without the ringing a global spline has across a step, and with
the derivatives of a curve (velocity, acceleration, jerk) rather than of differences.

With ``interpolation = "hold"`` each point holds until the next (zero velocity, acceleration
and jerk): a stream of position set-points as a firmware receives it.

CSV (UTF-8): a header ``t,x,y,z,yaw`` (yaw in rad) or ``t,x,y,z,yaw_deg`` (degrees),
times in s strictly increasing from >= 0, positions in m, at least two rows.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel

from ..blocks import jit_reference
from ..errors import InputError
from ..validation import MAX_WAYPOINT_BYTES, read_text_file
from .base import SPEC_CONFIG, Reference, register_reference

DEGREE = 5
NCOEF = DEGREE + 1
#: Limits on a waypoint file: closest spacing [s], last time [s], largest |value| [m or rad].
MIN_INTERVAL = 1e-3
MAX_TIME = 1e7
MAX_VALUE = 1e6
#: A change between two points faster than this [m/s, rad/s] is a jump: "local" pieces stop there.
JUMP_SPEED = 5.0


@jit_reference
def ppoly_kernel(t, p, r):
    """Evaluate four piecewise quintics (x, y, z, yaw) and derivatives 0..4.

    p = [n, breaks (n+1), coefficients (4 channels x 6 x n, highest power first)].
    """
    n = int(p[0])
    b0 = 1
    c0 = b0 + n + 1
    for i in range(18):
        r[i] = 0.0
    hold = False
    if t <= p[b0]:
        j = 0
        tau = 0.0
        hold = True
    elif t >= p[b0 + n]:
        j = n - 1
        tau = p[b0 + n] - p[b0 + n - 1]
        hold = True
    else:
        lo = 0
        hi = n  # breaks[lo] <= t < breaks[hi]
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if p[b0 + mid] <= t:
                lo = mid
            else:
                hi = mid
        j = lo
        tau = t - p[b0 + j]
    nderiv = 1 if hold else 5
    for ch in range(4):
        base = c0 + ch * NCOEF * n
        for d in range(nderiv):
            acc = 0.0
            for k in range(NCOEF - d):
                power = DEGREE - k  # power of tau in the undifferentiated term
                fall = 1.0
                for q in range(d):
                    fall *= power - q
                acc = acc * tau + p[base + k * n + j] * fall
            if ch < 3:
                r[3 * d + ch] = acc
            elif d < 3:
                r[15 + d] = acc


def _local_coefficients(t, y, jump):
    """(6, n) coefficients, highest power first, of the "local" pieces of one channel (module docstring).

    ``jump`` (n,) marks the steps: such a piece holds the value before it. Between steps and
    holds (pieces with no change), each run of points gets its own interpolating spline with
    not-a-knot ends: quintic from 6 points, cubic from 4, else straight lines. Its derivatives
    are the spline's own; derivatives taken from differences would not do: their ``O(h^2)``
    error comes back over ``1/h^3`` as jerk inside each piece (some 100 times the true jerk on
    a sine sampled at 10 ms), and the Mellinger flies the jerk as its body-rate set-point.
    """
    from scipy.interpolate import make_interp_spline  # here, not at import: scipy.interpolate costs ~0.5 s

    out = np.zeros((NCOEF, t.size - 1))
    out[DEGREE] = y[:-1]
    stop = np.flatnonzero(jump | (np.diff(y) == 0.0))
    for a, b in zip(np.r_[0, stop + 1], np.r_[stop, t.size - 1]):  # the run's points a..b, pieces a..b-1
        npts = b - a + 1
        if npts < 2:
            continue
        k = DEGREE if npts >= NCOEF else 3 if npts >= 4 else 1
        spl = make_interp_spline(t[a:b + 1], y[a:b + 1], k=k)
        for nu in range(k + 1):
            out[DEGREE - nu, a:b] = spl(t[a:b], nu=nu) / math.factorial(nu)
    return out


def waypoints_from_arrays(t, xyz, yaw, interpolation: str = "spline") -> Reference:
    """Build the spline reference from arrays.

    Parameters
    ----------
    t : (n,) array_like
        Times [s], strictly increasing, n >= 2.
    xyz : (n, 3) array_like
        Positions [m].
    yaw : (n,) array_like
        Yaw [rad].
    interpolation : {"spline", "local", "hold"}
        One quintic spline through all points, a spline per run between steps and holds, or each point held (module docstring).
    """
    from scipy.interpolate import make_interp_spline  # here, not at import: scipy.interpolate costs ~0.5 s

    t = np.asarray(t, float)
    data = np.column_stack([np.asarray(xyz, float), np.asarray(yaw, float)])
    n = len(t) - 1
    if interpolation == "hold":  # one more piece, from the last point on, holds the last value
        coefs = np.zeros((4, NCOEF, n + 1))
        coefs[:, DEGREE] = data.T
        breaks = np.append(t, t[-1] + 1.0)
        return Reference("waypoints", ppoly_kernel, np.concatenate([[float(n + 1)], breaks, coefs.ravel()]))
    if interpolation == "local":
        steps = np.abs(np.diff(data, axis=0)) > JUMP_SPEED * np.diff(t)[:, None]
        jump = np.any(steps[:, :3], axis=1)  # a step in the position is one in all three channels
        coefs = np.stack([_local_coefficients(t, data[:, ch], jump if ch < 3 else steps[:, 3]) for ch in range(4)])
        params = np.concatenate([[float(n)], t, coefs.ravel()])
        if not np.all(np.isfinite(params)):
            raise InputError("reference.file: the waypoints give a non-finite reference")
        return Reference("waypoints", ppoly_kernel, params)
    clamp = ([(1, 0.0), (2, 0.0)], [(1, 0.0), (2, 0.0)])
    coefs = np.zeros((4, NCOEF, n))
    for ch in range(4):
        try:
            spl = make_interp_spline(t, data[:, ch], k=DEGREE, bc_type=clamp)
        except (ValueError, np.linalg.LinAlgError) as err:
            raise InputError(f"reference.file: cannot fit a spline through the waypoints: {err}") from None
        for k in range(NCOEF):
            nu = DEGREE - k
            coefs[ch, k] = spl(t[:-1], nu=nu) / math.factorial(nu)
    params = np.concatenate([[float(n)], t, coefs.ravel()])
    if not np.all(np.isfinite(params)):
        raise InputError("reference.file: the waypoints give a non-finite spline")
    return Reference("waypoints", ppoly_kernel, params)


def load_waypoints(path: str | Path, interpolation: str = "spline") -> Reference:
    """Read a waypoint CSV (see module docstring) and build the reference.

    Raises
    ------
    InputError
        Unreadable, not a regular file or larger than
        :data:`~fxtquad.validation.MAX_WAYPOINT_BYTES`, wrong header, non-numeric or
        non-finite values, fewer than two rows, or times not strictly increasing.
    """
    path = Path(path)
    where = f"reference.file ({path})"
    # only a regular file of bounded size (not /dev/zero, not a FIFO); utf-8-sig: UTF-8 with
    # or without the byte-order mark spreadsheet programs write
    text = read_text_file(path, where, MAX_WAYPOINT_BYTES, encoding="utf-8-sig")
    try:
        rows = [row for row in csv.reader(io.StringIO(text, newline="")) if row and any(c.strip() for c in row)]
    except csv.Error as err:  # e.g. a NUL byte inside the file
        raise InputError(f"{where}: not a CSV file ({err})") from None
    if not rows:
        raise InputError(f"{where}: empty file")
    header = [c.strip() for c in rows[0]]
    if header[:4] != ["t", "x", "y", "z"] or len(header) != 5 or header[4] not in ("yaw", "yaw_deg"):
        raise InputError(f"{where}: header must be 't,x,y,z,yaw' or 't,x,y,z,yaw_deg', got {','.join(header)!r}")
    values = []
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != 5:
            raise InputError(f"{where}: line {i}: expected 5 values, got {len(row)}")
        try:
            if any("_" in c for c in row):  # float() would read 1_0 as 10
                raise ValueError
            vals = [float(c) for c in row]
        except ValueError:
            raise InputError(f"{where}: line {i}: non-numeric value in {row!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"{where}: line {i}: values must be finite")
        values.append(vals)
    if len(values) < 2:
        raise InputError(f"{where}: need at least two waypoints, got {len(values)}")
    arr = np.array(values)
    if arr[0, 0] < 0 or np.any(np.diff(arr[:, 0]) <= 0):
        raise InputError(f"{where}: times must start at >= 0 and be strictly increasing")
    # 1 ms apart is allowed: 0.009 - 0.008 is 0.000999...9 in binary, so compare with a
    # tolerance of a few units in the last place of the times
    tol = 1e-12 + 8 * np.spacing(np.abs(arr[1:, 0]))
    if np.any(np.diff(arr[:, 0]) < MIN_INTERVAL - tol) or arr[-1, 0] > MAX_TIME:
        raise InputError(f"{where}: waypoints must be at least {MIN_INTERVAL} s apart and end by {MAX_TIME:g} s")
    if np.any(np.abs(arr[:, 1:]) > MAX_VALUE):
        raise InputError(f"{where}: positions and yaw must stay within +-{MAX_VALUE:g}")
    yaw = np.deg2rad(arr[:, 4]) if header[4] == "yaw_deg" else arr[:, 4]
    return waypoints_from_arrays(arr[:, 0], arr[:, 1:4], yaw, interpolation)


class WaypointsSpec(BaseModel):
    """A CSV of t, x, y, z, yaw; ``file`` relative to the scenario file; ``interpolation``: "spline", "local" or "hold"."""

    model_config = SPEC_CONFIG
    kind: Literal["waypoints"]
    file: str
    interpolation: Literal["spline", "local", "hold"] = "spline"


def _build(spec: WaypointsSpec, base_dir) -> Reference:
    path = Path(spec.file)
    return load_waypoints(path if path.is_absolute() else Path(base_dir) / path, spec.interpolation)


register_reference(WaypointsSpec, _build)
