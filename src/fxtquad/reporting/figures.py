"""The paper's figures (Figs. 4-13) and the benchmark's own, drawn from finished runs.

Every function takes *run-like* objects, a :class:`~fxtquad.simulation.SimulationResult`
or a :class:`~fxtquad.reporting.rundir.RunData`, and reads only ``.column(name)``,
``.controller``, ``.status`` and ``.metrics`` (plus ``.label`` when present); nothing
here simulates. Each returns a :class:`matplotlib.figure.Figure` built with the
object-oriented API (no pyplot, no window: safe headless); :func:`save` writes
``<stem>.png`` and ``<stem>.svg``.

Units: the runs hold SI units and radians; the figures show metres, seconds, newtons
and **degrees** on every angle axis. Errors follow :mod:`fxtquad.metrics`:
e = reference - actual, the yaw error wrapped to [-180, 180) deg.

Long runs are thinned for drawing (:data:`MAX_POINTS` per time series, a min/max
envelope per bucket so spikes survive; :data:`MAX_3D_POINTS` per 3D path, evenly
strided); metrics are never computed from the thinned data.
"""

from __future__ import annotations

import math
import warnings
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .format import num

#: Most points drawn per time series (min/max envelope beyond that).
MAX_POINTS = 5000
#: Most points drawn per 3D path (even stride beyond that).
MAX_3D_POINTS = 2000

_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
            "#17becf", "#bcbd22", "#7f7f7f")
_REF_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.0}
_STYLE = {
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8,
    "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6, "lines.linewidth": 1.2,
    "axes.spines.top": False, "axes.spines.right": False, "svg.fonttype": "none",
    "svg.hashsalt": "fxtquad",  # clip-path ids from the content, not random: the same figure, the same file
    "savefig.dpi": 110, "figure.dpi": 110,
}


@contextmanager
def _style():
    with rc_context(_STYLE), warnings.catch_warnings():
        # a label from a run directory may hold characters the font lacks: drawn as a box,
        # not worth a warning on stderr
        warnings.filterwarnings("ignore", message=r"Glyph .* missing from", category=UserWarning)
        yield


def _new_figure(width: float, height: float) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


# -- reading run-like objects -------------------------------------------------------
def run_label(run) -> str:
    """Legend name of a run: its ``label`` if it has one, else the controller name."""
    return getattr(run, "label", None) or run.controller


def run_status(run) -> str:
    """How the run ended, as plain text (``"completed"``, ``"diverged"``, ...)."""
    return str(getattr(run.status, "value", run.status))


def _title(run, what: str) -> str:
    status = run_status(run)
    suffix = "" if status == "completed" else f" [{status}]"
    return f"{what}: {run_label(run)}{suffix}"


def tracking_errors(run) -> dict:
    """Errors e = ref - actual from the columns: x, y, z [m] and yaw [rad, wrapped to [-pi, pi)].

    Returns
    -------
    dict of str to (N,) ndarray
        Keys ``"x"``, ``"y"``, ``"z"``, ``"yaw"``, and ``"norm"`` (|e_xyz| [m]).
    """
    e = {ax: run.column(f"{ax}_ref") - run.column(ax) for ax in ("x", "y", "z")}
    e["yaw"] = (run.column("psi_ref") - run.column("psi") + np.pi) % (2 * np.pi) - np.pi
    e["norm"] = np.sqrt(e["x"] ** 2 + e["y"] ** 2 + e["z"] ** 2)
    return e


def controller_colors(labels) -> list[str]:
    """One colour per label: stable per name (CRC-32 into the palette), distinct within a figure."""
    used: set = set()
    out = []
    for name in labels:
        k = zlib.crc32(str(name).encode()) % len(_PALETTE)
        for j in range(len(_PALETTE)):
            c = _PALETTE[(k + j) % len(_PALETTE)]
            if c not in used or len(used) >= len(_PALETTE):
                break
        used.add(c)
        out.append(c)
    return out


# -- thinning -------------------------------------------------------------------------
def envelope_index(y: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Sorted row indices that keep each bucket's min and max of ``y`` (at most ``max_points``).

    Parameters
    ----------
    y : (N,) ndarray
    max_points : int

    Returns
    -------
    (M,) ndarray of int
        All of ``range(N)`` when N <= max_points; otherwise first, last, and per bucket
        the index of the minimum and of the maximum, in time order.
    """
    n = len(y)
    if n <= max_points:
        return np.arange(n)
    buckets = max(1, (max_points - 2) // 2)
    k = math.ceil(n / buckets)
    pad = buckets * k - n
    yy = np.asarray(y, dtype=float)
    yy = np.where(np.isfinite(yy), yy, 0.0)  # a picked non-finite row still draws as a gap
    if pad:
        yy = np.concatenate([yy, np.full(pad, yy[-1])])
    blocks = yy.reshape(buckets, k)
    base = np.arange(buckets) * k
    idx = np.concatenate([[0, n - 1], base + blocks.argmin(axis=1), base + blocks.argmax(axis=1)])
    return np.unique(np.clip(idx, 0, n - 1))


def stride_index(n: int, max_points: int = MAX_3D_POINTS) -> np.ndarray:
    """At most ``max_points`` evenly spaced indices of ``range(n)``, first and last included."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def _plot_series(ax, t, y, max_points=MAX_POINTS, **kw):
    idx = envelope_index(y, max_points)
    return ax.plot(t[idx], y[idx], **kw)


# -- keeping the view on the runs that stayed bounded -----------------------------------
#: A run whose data reaches further than this many spans outside the "good" data (the
#: reference, or the completed runs) is drawn clipped, so it does not flatten the others.
FAR = 3.0


def _finite_range(arrays):
    lo, hi = math.inf, -math.inf
    for a in arrays:
        a = np.asarray(a, dtype=float)
        a = a[np.isfinite(a)]
        if a.size:
            lo, hi = min(lo, float(a.min())), max(hi, float(a.max()))
    return (lo, hi) if lo <= hi else None


def focus_limits(good, every, margin: float = 0.08):
    """Axis limits around ``good`` data when ``every`` reaches far beyond it, else None.

    Parameters
    ----------
    good, every : iterable of ndarray
        The data to keep readable (e.g. completed runs) and all the data drawn.
    margin : float
        Padding as a share of the good span.

    Returns
    -------
    (lo, hi) or None
        None when everything fits within :data:`FAR` good spans (autoscale is fine),
        or when the good data has no spread (nothing to protect).
    """
    g, a = _finite_range(good), _finite_range(every)
    if g is None or a is None or g[1] <= g[0]:
        return None
    span = g[1] - g[0]
    if a[0] >= g[0] - FAR * span and a[1] <= g[1] + FAR * span:
        return None
    return g[0] - margin * span, g[1] + margin * span


def focus_box(ref_xyz, paths, margin: float = 0.08):
    """3D view limits around the reference when a path leaves it by far, else None.

    Parameters
    ----------
    ref_xyz : sequence of 3 ndarray
        Reference x, y, z [m].
    paths : sequence of (sequence of 3 ndarray)
        Flown x, y, z [m] per run.

    Returns
    -------
    list of 3 (lo, hi), or None
        The reference's box padded by ``margin`` of the largest span (so a constant
        axis still gets a sensible width); None if autoscaling is fine.
    """
    lims = [focus_limits([ref_xyz[k]], [ref_xyz[k]] + [p[k] for p in paths]) for k in range(3)]
    if all(lim is None for lim in lims):
        return None
    ranges = [_finite_range([ref_xyz[k]]) or (0.0, 0.0) for k in range(3)]
    pad = max(margin * max(hi - lo for lo, hi in ranges), 1e-3)
    return [(lo - pad, hi + pad) for lo, hi in ranges]


def _focus_3d(ax, ref_xyz, paths) -> bool:
    box = focus_box(ref_xyz, paths)
    if box is None:
        return False
    ax.set_xlim(*box[0])
    ax.set_ylim(*box[1])
    ax.set_zlim(*box[2])
    return True


def _completed(runs):
    return [r for r in runs if run_status(r) == "completed"]


# -- per-controller figures (paper Figs. 4-12) ---------------------------------------
def fig_spiral_3d(run, max_points: int = MAX_3D_POINTS) -> Figure:
    """3D tracking, reference vs flown path (paper Figs. 4, 7, 10).

    Parameters
    ----------
    run : SimulationResult or RunData
    max_points : int
        Most points drawn per path.

    Returns
    -------
    Figure
        One 3D axes, two lines: reference (dashed) and flown path; axes in m.
    """
    label = run_label(run)
    (color,) = controller_colors([label])
    with _style():
        fig = _new_figure(6.0, 5.0)
        ax = fig.add_subplot(projection="3d")
        idx = stride_index(len(run.column("t")), max_points)
        ref = [run.column(c)[idx] for c in ("x_ref", "y_ref", "z_ref")]
        path = [run.column(c)[idx] for c in ("x", "y", "z")]
        ax.plot(*ref, label="reference", **_REF_STYLE)
        ax.plot(*path, color=color, label=f"flown ({label})", axlim_clip=True)
        ax.scatter([path[0][0]], [path[1][0]], [path[2][0]], color=color, s=12)
        clipped = _focus_3d(ax, ref, [path])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(_title(run, "3D tracking") + ("\n(the path leaves the view)" if clipped else ""))
        ax.legend(loc="upper left")
    return fig


def fig_spiral_errors(run) -> Figure:
    """Errors of x, y, z [m] and yaw [deg] over time (paper Figs. 5, 8, 11).

    Returns
    -------
    Figure
        Four axes (x, y, z, yaw), one line each; e = ref - actual.
    """
    label = run_label(run)
    (color,) = controller_colors([label])
    t = run.column("t")
    e = tracking_errors(run)
    with _style():
        fig = _new_figure(8.0, 6.0)
        axes = fig.subplots(4, 1, sharex=True)
        for ax, key, unit, scale in zip(axes, ("x", "y", "z", "yaw"), ("m", "m", "m", "deg"),
                                        (1.0, 1.0, 1.0, 180.0 / np.pi)):
            _plot_series(ax, t, e[key] * scale, color=color, label=label)
            ax.set_ylabel(f"e_{key} [{unit}]")
            ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=0).set_label("_zero")
        axes[-1].set_xlabel("time [s]")
        axes[0].legend(loc="upper right")
        axes[0].set_title(_title(run, "Tracking errors (reference - actual)"))
    return fig


def fig_spiral_tracking(run) -> Figure:
    """x, y, z and roll, pitch, yaw with their references (paper Figs. 6, 9, 12).

    Returns
    -------
    Figure
        Six axes (x, y, z [m] left; roll, pitch, yaw [deg] right), two lines each
        (reference dashed, flown). Roll/pitch references are the controller's
        desired attitude (``phi_ref``, ``theta_ref``).
    """
    label = run_label(run)
    (color,) = controller_colors([label])
    t = run.column("t")
    deg = 180.0 / np.pi
    panels = [("x", "x_ref", "x [m]", 1.0), ("phi", "phi_ref", "roll [deg]", deg),
              ("y", "y_ref", "y [m]", 1.0), ("theta", "theta_ref", "pitch [deg]", deg),
              ("z", "z_ref", "z [m]", 1.0), ("psi", "psi_ref", "yaw [deg]", deg)]
    with _style():
        fig = _new_figure(10.0, 6.5)
        axes = fig.subplots(3, 2, sharex=True)
        for ax, (col, ref, ylabel, scale) in zip(axes.flat, panels):
            _plot_series(ax, t, run.column(ref) * scale, label="reference", **_REF_STYLE)
            _plot_series(ax, t, run.column(col) * scale, color=color, label=label)
            ax.set_ylabel(ylabel)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        axes[0, 0].legend(loc="best")
        fig.suptitle(_title(run, "Tracking of position and attitude"))
    return fig


def fig_motor_forces(run) -> Figure:
    """Motor forces F1..F4 [N] over time with the feasible band [0, limit] shaded.

    The limit is the metrics key ``motor_force_limit``. When the forces leave the band
    by far (start-up spikes), the y axis is symmetric-log, linear inside +-limit.

    Returns
    -------
    Figure
        One axes, four lines (f1..f4).
    """
    t = run.column("t")
    limit = run.metrics.get("motor_force_limit")
    limit = float(limit) if isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0 else None
    share = run.metrics.get("infeasible_share")
    with _style():
        fig = _new_figure(8.0, 3.8)
        ax = fig.subplots()
        if limit is not None:
            ax.axhspan(0.0, limit, color="#2ca02c", alpha=0.12, label=f"feasible [0, {num(limit, '.3g')}] N")
        fmax = 0.0
        for i, color in zip(range(1, 5), ("#1f77b4", "#d62728", "#ff7f0e", "#9467bd")):
            f = run.column(f"f{i}")
            finite = f[np.isfinite(f)]
            fmax = max(fmax, float(np.max(np.abs(finite))) if finite.size else 0.0)
            _plot_series(ax, t, f, color=color, linewidth=0.9, label=f"F{i}")
        if limit is not None and fmax > 5 * limit:
            ax.set_yscale("symlog", linthresh=limit, linscale=2.0)
            ax.set_ylabel("motor force [N] (symlog)")
        else:
            ax.set_ylabel("motor force [N]")
        ax.set_xlabel("time [s]")
        extra = f", outside the band {num(100 * share, '.2g')} % of steps" if isinstance(share, (int, float)) else ""
        ax.set_title(_title(run, "Motor forces") + extra)
        ax.legend(loc="upper right", ncol=5)
    return fig


# -- overlays of several runs ---------------------------------------------------------
def fig_step_x(runs, tolerance: float | None = None) -> Figure:
    """Fig. 13: the 1 m step in x, several runs overlaid, with the reference.

    Parameters
    ----------
    runs : sequence of SimulationResult or RunData
    tolerance : float, optional
        Settling band half-width [m], shaded around the final reference.

    Returns
    -------
    Figure
        One axes: the reference (dashed, from the first run) and one line per run.
    """
    runs = list(runs)
    labels = [run_label(r) for r in runs]
    with _style():
        fig = _new_figure(8.0, 4.0)
        ax = fig.subplots()
        if runs:
            t0, xr = runs[0].column("t"), runs[0].column("x_ref")
            _plot_series(ax, t0, xr, label="reference", **_REF_STYLE)
            if tolerance:
                ax.axhspan(xr[-1] - tolerance, xr[-1] + tolerance, color="0.6", alpha=0.2,
                           label=f"+-{num(tolerance, 'g')} m")
        for run, label, color in zip(runs, labels, controller_colors(labels)):
            status = run_status(run)
            extra = "" if status == "completed" else f" [{status}]"
            _plot_series(ax, run.column("t"), run.column("x"), color=color, label=f"{label}{extra}")
        good = [runs[0].column("x_ref")] + [r.column("x") for r in _completed(runs)] if runs else []
        lim = focus_limits(good, good + [r.column("x") for r in runs])
        if lim:
            ax.set_ylim(*lim)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("x [m]")
        ax.set_title("Step of 1 m in x (Fig. 13)" + (": runs that diverged leave the axes" if lim else ""))
        ax.legend(loc="lower right")
    return fig


def fig_errors_all(runs) -> Figure:
    """All runs' errors overlaid: |e_xyz| [m] on a log axis, then e_x, e_y, e_z [m], e_yaw [deg].

    Returns
    -------
    Figure
        Five axes (norm on top, four per-axis panels below), one line per run in each.
    """
    runs = list(runs)
    labels = [run_label(r) for r in runs]
    colors = controller_colors(labels)
    with _style():
        fig = _new_figure(10.0, 8.0)
        grid = fig.add_gridspec(3, 2, height_ratios=[1.3, 1, 1])
        top = fig.add_subplot(grid[0, :])
        panels = [fig.add_subplot(grid[1 + i // 2, i % 2], sharex=top) for i in range(4)]
        keys, scales = ("x", "y", "z", "yaw"), (1.0, 1.0, 1.0, 180.0 / np.pi)
        good = {k: [] for k in keys}
        every = {k: [] for k in keys}
        for run, label, color in zip(runs, labels, colors):
            t = run.column("t")
            e = tracking_errors(run)
            norm = np.where(e["norm"] > 0, e["norm"], np.nan)  # log axis: exact zeros are gaps
            status = run_status(run)
            _plot_series(top, t, norm, color=color,
                         label=label + ("" if status == "completed" else f" [{status}]"))
            for ax, key, scale in zip(panels, keys, scales):
                _plot_series(ax, t, e[key] * scale, color=color, linewidth=0.9, label=label)
                every[key].append(e[key] * scale)
                if status == "completed":
                    good[key].append(e[key] * scale)
        top.set_yscale("log")
        top.set_ylabel("|e_xyz| [m]")
        top.set_title("Position-error norm, all controllers")
        top.legend(loc="upper right", ncol=min(4, max(1, len(runs))))
        for ax, key, unit in zip(panels, keys, ("m", "m", "m", "deg")):
            ax.set_ylabel(f"e_{key} [{unit}]")
            lim = focus_limits(good[key], every[key])
            if lim:  # diverged runs would flatten the others
                ax.set_ylim(*lim)
                ax.set_title("runs that diverged leave the axes", fontsize=8, loc="right")
        for ax in panels[2:]:
            ax.set_xlabel("time [s]")
    return fig


def fig_condition(runs, title: str) -> Figure:
    """Position-error norm [m, log] and tilt [deg] of every controller under one condition.

    Returns
    -------
    Figure
        Two axes sharing time: |e_xyz| on a log scale (failed runs marked in the legend)
        and the tilt of the thrust axis, acos(cos phi cos theta).
    """
    runs = list(runs)
    labels = [run_label(r) for r in runs]
    colors = controller_colors(labels)
    with _style():
        fig = _new_figure(10.0, 6.5)
        top = fig.add_subplot(2, 1, 1)
        bottom = fig.add_subplot(2, 1, 2, sharex=top)
        for run, label, color in zip(runs, labels, colors):
            t = run.column("t")
            e = tracking_errors(run)
            norm = np.where(e["norm"] > 0, e["norm"], np.nan)
            status = run_status(run)
            failed = bool(getattr(run, "metrics", {}).get("failed", status != "completed"))
            mark = f" [{status}]" if status != "completed" else (" [failed]" if failed else "")
            _plot_series(top, t, norm, color=color, label=label + mark)
            tilt = np.degrees(np.arccos(np.clip(np.cos(run.column("phi")) * np.cos(run.column("theta")), -1, 1)))
            _plot_series(bottom, t, tilt, color=color, linewidth=0.9)
        top.set_yscale("log")
        top.set_ylabel("|e_xyz| [m]")
        top.set_title(title)
        top.legend(loc="upper right", ncol=min(4, max(1, len(runs))), fontsize=8)
        bottom.set_ylabel("tilt [deg]")
        bottom.set_xlabel("time [s]")
    return fig


def _columns_or_zeros(run, names) -> np.ndarray:
    n = len(run.column("t"))
    out = np.zeros((n, len(names)))
    for i, name in enumerate(names):
        try:
            out[:, i] = run.column(name)
        except KeyError:  # not logged: that block was off
            pass
    return out


def applied_force(run) -> np.ndarray:
    """(N, 3) force the plant added in the world frame [N]: drag on the logged state and wind
    (:func:`fxtquad.plant.quadrotor.drag_force`) plus the external force ``fd_*``.

    ``run`` is a :class:`~fxtquad.simulation.SimulationResult` or a run directory's
    :class:`~fxtquad.reporting.rundir.RunData` (drag from its resolved ``scenario.toml``).
    """
    from ..environment.wind import Aero
    from ..plant.quadrotor import STATE_COLUMNS, drag_force

    cfg = getattr(run, "scenario_config", None)
    aero = Aero.model_validate(cfg.get("aero") or {}) if cfg is not None else run.scenario.aero
    states = np.zeros((len(run.column("t")), 12))
    for name, idx in STATE_COLUMNS:
        states[:, idx] = run.column(name)
    wind = _columns_or_zeros(run, ("wind_x", "wind_y", "wind_z"))
    drag = drag_force(states, wind, aero.drag) if aero.active else 0.0
    return drag + _columns_or_zeros(run, ("fd_x", "fd_y", "fd_z"))


def has_estimate(run) -> bool:
    """Whether the run logged a disturbance observer's force estimate ``dhat_x..dhat_z``."""
    try:
        run.column("dhat_x")
    except KeyError:
        return False
    return True


def fig_estimate_vs_truth(run, title: str | None = None, t_window: float = 20.0) -> Figure:
    """A disturbance observer's force estimate against the force the plant applied (:func:`applied_force`).

    Parameters
    ----------
    run : SimulationResult or RunData
        A flight of a controller with an observer (``dhat_*`` logged).
    title : str, optional
        Default: the run's label and status.
    t_window : float
        Seconds drawn from the start [s].

    Returns
    -------
    Figure
        Three axes (x, y, z [N]) over the first ``t_window`` seconds: truth and ``dhat_*``.
    """
    truth = applied_force(run)
    est = _columns_or_zeros(run, ("dhat_x", "dhat_y", "dhat_z"))
    title = title or _title(run, "Force estimate vs applied force")
    t = run.column("t")
    w = t <= t_window
    with _style():
        fig = _new_figure(10.0, 7.0)
        axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
        for i, (ax, name) in enumerate(zip(axes, ("x", "y", "z"))):
            _plot_series(ax, t[w], truth[w, i], color="0.2", linewidth=1.4, label="applied (drag + external)")
            _plot_series(ax, t[w], est[w, i], color="tab:red", linewidth=0.9, label=f"estimate dhat_{name}")
            ax.set_ylabel(f"F_{name} [N]")
        axes[0].set_title(title)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time [s]")
    return fig


def fig_paths_3d(runs, max_points: int = MAX_3D_POINTS) -> Figure:
    """Several flown paths in one 3D axes, with the first run's reference.

    Returns
    -------
    Figure
        One 3D axes: the reference (dashed) and one line per run; axes in m.
    """
    runs = list(runs)
    labels = [run_label(r) for r in runs]
    with _style():
        fig = _new_figure(6.5, 5.5)
        ax = fig.add_subplot(projection="3d")
        paths, ref = [], None
        if runs:
            r0 = runs[0]
            idx = stride_index(len(r0.column("t")), max_points)
            ref = [r0.column(c)[idx] for c in ("x_ref", "y_ref", "z_ref")]
            ax.plot(*ref, label="reference", **_REF_STYLE)
        for run, label, color in zip(runs, labels, controller_colors(labels)):
            idx = stride_index(len(run.column("t")), max_points)
            paths.append([run.column(c)[idx] for c in ("x", "y", "z")])
            status = run_status(run)
            ax.plot(*paths[-1], color=color, label=label + ("" if status == "completed" else f" [{status}]"),
                    axlim_clip=True)
        clipped = ref is not None and _focus_3d(ax, ref, paths)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title("Flown paths" + ("\n(some paths leave the view)" if clipped else ""))
        ax.legend(loc="upper left")
    return fig


# -- benchmark summaries ----------------------------------------------------------------
def fig_fixed_time_settling(rows, t_max: dict, xlabel: str = "initial error |e0| [m]",
                            title: str = "Fixed-time convergence: settling time vs initial error") -> Figure:
    """Settling time vs initial error (log x) per controller, with each T_max as a line.

    Parameters
    ----------
    rows : sequence of dict
        ``{"controller", "direction", "e0", "settling_time"}``; e0 is the initial error's
        size (SI units: m), settling time [s]; a non-finite settling time (never settled,
        or diverged) is drawn as a cross on the top edge.
    t_max : dict of str to float
        Controller -> fixed-time bound T_max [s].
    xlabel, title : str
        Axis label (with the initial error's unit) and title.

    Returns
    -------
    Figure
        One axes: per controller one line, the worst settling time over the directions
        at each e0, with each direction's run as a small dot; one horizontal dotted line
        per T_max.
    """
    rows = list(rows)
    ctrls = list(dict.fromkeys([r["controller"] for r in rows] + list(t_max)))
    colors = dict(zip(ctrls, controller_colors(ctrls)))
    with _style():
        fig = _new_figure(8.0, 4.5)
        ax = fig.subplots()
        unsettled = []
        for c in ctrls:
            pts = [(abs(_num(r["e0"])), _num(r.get("settling_time"))) for r in rows if r["controller"] == c]
            pts = [(e, st) for e, st in pts if math.isfinite(e) and e > 0]
            unsettled += [(e, c) for e, st in pts if not math.isfinite(st)]
            fin = [(e, st) for e, st in pts if math.isfinite(st)]
            if fin:
                ax.scatter([p[0] for p in fin], [p[1] for p in fin], s=9, color=colors[c], alpha=0.45,
                           linewidths=0)
            e0s = sorted({e for e, _ in pts})
            worst = [max(st for e, st in pts if e == e0) for e0 in e0s]
            keep = [(e, w) for e, w in zip(e0s, worst) if math.isfinite(w)]
            if keep:
                ax.plot([k[0] for k in keep], [k[1] for k in keep], color=colors[c], marker="o", markersize=4,
                        label=f"{c} (worst direction)")
        for c in ctrls:
            bound = _num(t_max.get(c))
            if math.isfinite(bound):
                ax.axhline(bound, color=colors[c], linestyle=":", linewidth=1.4, label=f"T_max {c} = {num(bound, '.3g')} s")
        ax.set_xscale("log")
        if unsettled:
            top = ax.get_ylim()[1]
            ax.scatter([u[0] for u in unsettled], [top] * len(unsettled), marker="x", clip_on=False,
                       color=[colors[u[1]] for u in unsettled], label="did not settle")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("settling time [s]")
        ax.set_title(title)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def fig_compute_time(rows, paper: dict | None = None) -> Figure:
    """Per-step compute time per controller [us], compiled and pure Python, log scale (Table 3).

    Parameters
    ----------
    rows : sequence of dict
        ``{"controller", "compiled_us", "python_us"}`` [us per step]; missing or
        non-finite entries are left out.
    paper : dict, optional
        Table 3 as printed, ``{"with_integral_ms", "without_integral_ms"}`` [ms],
        drawn as horizontal reference lines.

    Returns
    -------
    Figure
        One axes, one bar per finite (controller, engine) value.
    """
    rows = list(rows)
    names = [r["controller"] for r in rows]
    x = np.arange(len(rows))
    w = 0.38
    with _style():
        fig = _new_figure(max(6.0, 1.0 + 0.9 * len(rows)), 4.2)
        ax = fig.subplots()
        for off, key, color, label in ((-w / 2, "compiled_us", "#1f77b4", "compiled"),
                                       (w / 2, "python_us", "#ff7f0e", "pure Python")):
            vals = np.array([_num(r.get(key)) for r in rows])
            ok = np.isfinite(vals) & (vals > 0)
            if ok.any():
                bars = ax.bar(x[ok] + off, vals[ok], width=w, color=color, label=label)
                ax.bar_label(bars, fmt="%.3g", fontsize=7, padding=1)
        if paper:
            for key, style, text in (("with_integral_ms", "-.", "paper, with integral"),
                                     ("without_integral_ms", ":", "paper, without integral")):
                v = _num(paper.get(key))
                if math.isfinite(v) and v > 0:
                    ax.axhline(v * 1000.0, color="0.3", linestyle=style, linewidth=1.0,
                               label=f"{text} ({num(v * 1000.0, '.3g')} us)")
        ax.set_yscale("log")
        if len(rows) > 4:
            ax.set_xticks(x, names, rotation=25, ha="right", rotation_mode="anchor")
        else:
            ax.set_xticks(x, names)
        ax.set_ylabel("compute time per step [us]")
        ax.set_title("Controller compute time per step (Table 3)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(axis="x", visible=False)
    return fig


# -- the benchmark's scorecards ------------------------------------------------------------
def fig_success_heat(conditions, vehicles, rate, title: str) -> Figure:
    """Success rate by condition (rows) and vehicle (columns), ``rate`` of shape (conditions, vehicles) in [0, 1]."""
    from .format import num

    rate = np.asarray(rate, dtype=float)
    with _style():
        fig = _new_figure(1.6 + 1.3 * len(vehicles), 0.9 + 0.32 * len(conditions))
        ax = fig.add_subplot()
        im = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
        ax.set_xticks(range(len(vehicles)), vehicles)
        ax.set_yticks(range(len(conditions)), conditions)
        ax.grid(False)
        for i in range(len(conditions)):
            for j in range(len(vehicles)):
                ax.text(j, i, num(rate[i, j], ".0f", 100.0) + " %", ha="center", va="center", fontsize=8)
        fig.colorbar(im, ax=ax, label="success rate")
        ax.set_title(title)
    return fig


def fig_margins(margins, vehicles) -> Figure:
    """Stress margins as bars, one panel per stress test, one bar per vehicle; the whisker is one
    grid step. ``margins``: the scorecard's ``margins`` entries."""
    stresses = list(dict.fromkeys(m["stress"] for m in margins))
    with _style():
        fig = _new_figure(2.4 * len(stresses) + 1.0, 2.6)
        axs = fig.subplots(1, len(stresses), squeeze=False)[0]
        colors = controller_colors(vehicles)
        for ax, s in zip(axs, stresses):
            sel = [m for m in margins if m["stress"] == s]
            for k, m in enumerate(sel):
                v = m["margin"] if m["margin"] is not None else 0.0
                ax.bar(k, v, color=colors[vehicles.index(m["vehicle"])] if m["vehicle"] in vehicles else "grey")
                ax.errorbar(k, v, yerr=[[0.0], [m["resolution"]]], color="black", capsize=3, lw=0.8)
                if m["status"] != "bracketed":
                    ax.text(k, v, "< lowest" if m["status"] == "fails at lo" else "> highest", ha="center",
                            va="bottom", fontsize=7)
            ax.set_xticks(range(len(sel)), [m["vehicle"] for m in sel], rotation=30, ha="right", fontsize=7)
            ax.set_title(s)
            ax.set_ylabel(f"{sel[0]['quantity']} [{sel[0]['unit']}]", fontsize=7)
    return fig


def fig_cell_rms(conditions, values) -> Figure:
    """Box plots per condition of the cells' median position RMS [m] (``values[i]``: condition ``i``'s cells)."""
    with _style():
        fig = _new_figure(max(5.0, 0.55 * len(conditions) + 1.5), 3.0)
        ax = fig.add_subplot()
        keep = [(d, c) for d, c in zip(values, conditions) if d]
        if keep:
            ax.boxplot([d for d, _ in keep], showfliers=True, flierprops={"markersize": 2})
            ax.set_xticks(range(1, len(keep) + 1), [c for _, c in keep], rotation=30, ha="right", fontsize=7)
            ax.set_yscale("log")
        ax.set_ylabel("position RMS, cell median [m]")
        ax.set_title("Tracking RMS by condition (over tasks and vehicles)")
    return fig


def fig_success_lines(labels, conditions, rates, legend: str = "controller (score)") -> Figure:
    """Success rate per condition, one line per label (``rates[i][j]``: label ``i``, condition ``j``)."""
    colors = controller_colors(labels)
    with _style():
        fig = _new_figure(max(6.0, 0.6 * len(conditions) + 2.5), 3.2)
        ax = fig.add_subplot()
        for lab, col, r in zip(labels, colors, rates):
            ax.plot(range(len(conditions)), r, marker="o", color=col, label=lab)
        ax.set_xticks(range(len(conditions)), conditions, rotation=30, ha="right", fontsize=7)
        ax.set_ylim(-0.03, 1.03)
        ax.set_ylabel("success rate")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), title=legend)
    return fig


def svg_text(fig: Figure) -> str:
    """A figure as an inline ``<svg>`` element (no XML prologue, no date: the same figure, the same text)."""
    import io

    buf = io.StringIO()
    with _style():
        fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    return text[text.index("<svg"):]


# -- writing ----------------------------------------------------------------------------
def save(fig: Figure, out_dir: str | Path, stem: str) -> Path:
    """Write ``out_dir/<stem>.png`` and ``out_dir/<stem>.svg``; return the PNG path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{stem}.png"
    with _style():
        fig.savefig(png, format="png")
        fig.savefig(out / f"{stem}.svg", format="svg", metadata={"Date": None})
    return png


def save_all(jobs, out_dir: str | Path, workers: int | None = None) -> dict[str, Path]:
    """Draw and :func:`save` many figures; ``{stem: PNG path}`` in the order of ``jobs``.

    Parameters
    ----------
    jobs : iterable of (stem, draw, args)
        ``draw(*args)`` returns the figure written as ``out_dir/<stem>.png|svg``.
    out_dir : str or Path
    workers : int, optional
        Processes to draw in (default: every core). Drawing is nearly all of a report's figure
        time and each figure is independent, so the jobs are shared among forked workers
        (:func:`fxtquad._parallel.fork_map`); the files are the same as drawn one by one here.
    """
    from .._parallel import fork_map

    jobs = list(jobs)
    paths = fork_map(lambda job: save(job[1](*job[2]), out_dir, job[0]), jobs, workers)
    return {job[0]: path for job, path in zip(jobs, paths)}


def data_lines(ax) -> list[Line2D]:
    """The lines of an axes that carry data (not zero lines or helpers labelled ``_...``)."""
    return [ln for ln in ax.get_lines() if not str(ln.get_label()).startswith("_")]
