"""Figures, the report renderer, and reading run directories back; nothing here simulates.

- :mod:`.rundir`: :func:`load_run` reads what ``fxtquad run`` wrote into a :class:`RunData`;
- :mod:`.figures`: the paper's Figs. 4-13 and the benchmark figures (matplotlib, headless);
- :mod:`.interactive`: the plotly 3D view of report.html;
- :mod:`.format`: how a number is shown (:func:`num`) and the one table builder (:class:`Table`);
- :mod:`.document`: a report as chapters of blocks, rendered to Markdown and to one self-contained
  HTML page (markdown-it-py, the jinja2 page shell in ``templates/``) by one renderer;
- :mod:`.workflows`: :func:`plot_run` and :func:`compare_runs` behind ``fxtquad plot`` / ``compare``.

Figures and reports take SI units and radians and show degrees on angle axes.
"""

import importlib

#: Public name -> the module that defines it (imported on first use: importing the package
#: does not import matplotlib or plotly, so ``fxtquad run`` can format its summary cheaply).
_WHERE = {
    **dict.fromkeys(["Chapter", "Document", "Figure", "render_html", "render_markdown", "write_report"], "document"),
    **dict.fromkeys(["fig_compute_time", "fig_errors_all", "fig_fixed_time_settling", "fig_motor_forces",
                     "fig_paths_3d", "fig_spiral_3d", "fig_spiral_errors", "fig_spiral_tracking", "fig_step_x",
                     "save"], "figures"),
    **dict.fromkeys(["Cell", "Table", "num"], "format"),
    "plotly_spiral_3d": "interactive",
    **dict.fromkeys(["RunData", "load_run", "load_runs"], "rundir"),
    **dict.fromkeys(["Comparison", "compare_runs", "metrics_table", "plot_run"], "workflows"),
}
__all__ = sorted(_WHERE)


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
