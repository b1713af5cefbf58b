"""What ``fxtquad plot`` and ``fxtquad compare`` do, usable from Python with the same result.

Both only read run directories written by ``fxtquad run`` (see :mod:`.rundir`); nothing
is simulated again. Inputs are read and checked before any output is written, so a bad
run directory leaves the output directory untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..outputs import check_target, staged_output
from . import figures as F
from .document import slug
from .format import Table, num
from .rundir import RunData, load_run, load_runs

_DEG = 180.0 / math.pi

#: Columns of the comparison table: header, metrics key, scale (to the unit in the header).
COMPARE_COLUMNS = (
    ("x RMS [m]", "x_rms", 1.0), ("y RMS [m]", "y_rms", 1.0), ("z RMS [m]", "z_rms", 1.0),
    ("yaw RMS [deg]", "yaw_rms", _DEG),
    ("x max [m]", "x_max", 1.0), ("y max [m]", "y_max", 1.0), ("z max [m]", "z_max", 1.0),
    ("settling (pos.) [s]", "settling_time_position", 1.0), ("max tilt [deg]", "max_tilt", _DEG),
    ("F min [N]", "motor_force_min", 1.0), ("F max [N]", "motor_force_max", 1.0),
    ("outside F band [%]", "infeasible_share", 100.0),
)


def plot_run(run_dir: str | Path, out_dir: str | Path | None = None, *, force: bool = False,
             command: str = "fxtquad.reporting.plot_run") -> dict[str, Path]:
    """Draw the standard figures of one run directory.

    Parameters
    ----------
    run_dir : str or Path
        A directory written by ``fxtquad run``.
    out_dir : str or Path, optional
        Where to write; default ``run_dir/figures``. Written whole or not at all, with a
        ``manifest.json`` (:mod:`fxtquad.outputs`).
    force : bool
        Replace a non-empty ``out_dir`` that is not a complete fxtquad output.
    command : str
        Recorded in the manifest.

    Returns
    -------
    dict of str to Path
        Stem -> PNG path: ``<scenario>_3d_<c>``, ``<scenario>_errors_<c>``,
        ``<scenario>_tracking_<c>``, ``motor_forces_<c>``, and ``estimate_<c>`` when the run
        logged a disturbance observer's estimate (SVG beside each PNG).

    Raises
    ------
    InputError
        Missing, malformed or incomplete run directory (its manifest must match its files),
        ``out_dir`` is a file, is the run directory, or holds other files (without ``force``).
    """
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "figures"
    check_target(out, force=force, protect=[run_dir])
    c, sc = slug(run.label), slug(run.scenario or "run")
    figs = {f"{sc}_3d_{c}": F.fig_spiral_3d, f"{sc}_errors_{c}": F.fig_spiral_errors,
            f"{sc}_tracking_{c}": F.fig_spiral_tracking, f"motor_forces_{c}": F.fig_motor_forces}
    if F.has_estimate(run):  # a controller with a disturbance observer
        figs[f"estimate_{c}"] = F.fig_estimate_vs_truth
    with staged_output(out, command=command, scenario_sha256=run.scenario_sha256, force=force,
                       protect=[run_dir], extra={"inputs": [_input(run)]}) as tmp:
        F.save_all([(stem, draw, (run,)) for stem, draw in figs.items()], tmp)
    return {stem: out / f"{stem}.png" for stem in figs}


def _input(run) -> dict:
    return {"run": str(run.path), "scenario_sha256": run.scenario_sha256}


def metrics_table(runs) -> Table:
    """The comparison table: one row per run, its controller, scenario, status and metrics (angles in deg).

    Parameters
    ----------
    runs : sequence of RunData or SimulationResult

    Returns
    -------
    Table
        Text cells (:func:`~.format.num`); the metric columns aligned right.
    """
    headers = ["run", "controller", "scenario", "status"] + [h for h, _, _ in COMPARE_COLUMNS]
    rows = []
    for r in runs:
        m = r.metrics
        scenario = r.scenario if isinstance(r.scenario, str) else getattr(getattr(r.scenario, "scenario", None),
                                                                          "name", "")
        rows.append([F.run_label(r), r.controller, scenario, F.run_status(r)]
                    + [num(m.get(key), scale=scale) for _, key, scale in COMPARE_COLUMNS])
    return Table(headers, rows, right=tuple(range(4, len(headers))))


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare_runs` wrote.

    Attributes
    ----------
    runs : list of RunData
    table : Table
        The metrics table (:func:`metrics_table`).
    figures : dict of str to Path
        ``errors_all`` and ``paths_3d`` PNG paths.
    markdown : Path
        ``compare.md``.
    """

    runs: list
    table: Table
    figures: dict
    markdown: Path

    @property
    def headers(self) -> list:
        """The table's header (as before :attr:`table` existed)."""
        return self.table.header

    @property
    def rows(self) -> list:
        """The table's text rows."""
        return self.table.rows


def compare_runs(run_dirs, out_dir: str | Path, *, force: bool = False,
                 command: str = "fxtquad.reporting.compare_runs") -> Comparison:
    """Overlay several run directories: errors, 3D paths, and a metrics table.

    Parameters
    ----------
    run_dirs : sequence of str or Path
        At least two directories written by ``fxtquad run``.
    out_dir : str or Path
        Receives ``errors_all.{png,svg}``, ``paths_3d.{png,svg}``, ``compare.md`` and
        ``manifest.json``, whole or not at all (:mod:`fxtquad.outputs`).
    force : bool
        Replace a non-empty ``out_dir`` that is not a complete fxtquad output.
    command : str
        Recorded in the manifest.

    Returns
    -------
    Comparison

    Raises
    ------
    InputError
        Fewer than two runs, a missing, malformed or incomplete run directory, or ``out_dir``
        is a file, one of the runs, or holds other files (without ``force``).
    """
    run_dirs = list(run_dirs)
    if len(run_dirs) < 2:
        raise InputError(f"compare: give at least two run directories (got {len(run_dirs)})")
    out = Path(out_dir)
    check_target(out, force=force, protect=run_dirs)
    runs: list[RunData] = load_runs(run_dirs)
    table = metrics_table(runs)
    figs = {"errors_all": out / "errors_all.png", "paths_3d": out / "paths_3d.png"}
    lines = ["# Run comparison", "", "Errors e = reference - actual (SI units; angles in degrees).", "",
             table.markdown(), "", "## Runs", ""]
    lines += [f"- **{r.label}**: `{r.path}`: {r.status}: {r.message}" for r in runs]
    lines += ["", "## Figures", ""] + [f"![{stem}]({p.name})" for stem, p in figs.items()] + [""]
    with staged_output(out, command=command, force=force, protect=run_dirs,
                       extra={"inputs": [_input(r) for r in runs]}) as tmp:
        F.save(F.fig_errors_all(runs), tmp, "errors_all")
        F.save(F.fig_paths_3d(runs), tmp, "paths_3d")
        (tmp / "compare.md").write_text("\n".join(lines), encoding="utf-8")
    return Comparison(runs=runs, table=table, figures=figs, markdown=out / "compare.md")
