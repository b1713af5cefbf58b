"""Figures, the HTML report, and reading run directories back; nothing here simulates.

- :mod:`.rundir`: :func:`load_run` reads what ``fxtquad run`` wrote into a :class:`RunData`;
- :mod:`.figures`: the paper's Figs. 4-13 and the benchmark figures (matplotlib, headless);
- :mod:`.html`: :func:`write_figures` and the self-contained :func:`write_html_report`;
- :mod:`.workflows`: :func:`plot_run` and :func:`compare_runs` behind ``fxtquad plot`` / ``compare``.

Figures and report take SI units and radians and show degrees on angle axes.
"""

from .figures import (
    fig_compute_time, fig_errors_all, fig_fixed_time_settling, fig_motor_forces, fig_paths_3d, fig_spiral_3d,
    fig_spiral_errors, fig_spiral_tracking, fig_step_x, save,
)
from .html import plotly_spiral_3d, write_figures, write_html_report
from .rundir import RunData, load_run, load_runs
from .workflows import Comparison, compare_runs, metrics_table, plot_run

__all__ = ["Comparison", "RunData", "compare_runs", "fig_compute_time", "fig_errors_all", "fig_fixed_time_settling",
           "fig_motor_forces", "fig_paths_3d", "fig_spiral_3d", "fig_spiral_errors", "fig_spiral_tracking",
           "fig_step_x", "load_run", "load_runs", "metrics_table", "plot_run", "plotly_spiral_3d", "save",
           "write_figures", "write_html_report"]
