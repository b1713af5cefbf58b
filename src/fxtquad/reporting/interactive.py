"""Interactive views for report.html: a plotly 3D view of flown paths (offline, plotly.js inlined)."""

from __future__ import annotations

import html

from . import figures as F

_PLOT_DIV = "spiral-3d"


def plotly_spiral_3d(spiral_runs, include_plotlyjs: bool = True, div_id: str = _PLOT_DIV,
                     max_points: int = F.MAX_3D_POINTS) -> str:
    """An HTML fragment: an interactive plotly 3D view of the flown paths and the reference.

    Parameters
    ----------
    spiral_runs : sequence of SimulationResult or RunData
    include_plotlyjs : bool
        Inline plotly.js (True for the first plot of a page, False after).
    div_id : str
        The id of the plot's ``<div>``.
    max_points : int
        Most points per trace (even stride).

    Returns
    -------
    str
        ``<div>`` plus ``<script>``; no network access (plotly.js inlined or already on the page).
    """
    import plotly.graph_objects as go

    runs = list(spiral_runs)
    labels = [F.run_label(r) for r in runs]
    fig = go.Figure()
    ref, paths = None, []
    if runs:
        r0 = runs[0]
        idx = F.stride_index(len(r0.column("t")), max_points)
        ref = [r0.column(c)[idx] for c in ("x_ref", "y_ref", "z_ref")]
        fig.add_trace(go.Scatter3d(x=r0.column("x_ref")[idx], y=r0.column("y_ref")[idx], z=r0.column("z_ref")[idx],
                                   mode="lines", name="reference", line={"color": "black", "width": 3, "dash": "dash"},
                                   hovertemplate="reference<br>x %{x:.3f} m<br>y %{y:.3f} m<br>z %{z:.3f} m"
                                                 "<extra></extra>"))
    for run, label, color in zip(runs, labels, F.controller_colors(labels)):
        idx = F.stride_index(len(run.column("t")), max_points)
        t = run.column("t")[idx]
        status = F.run_status(run)
        name = label if status == "completed" else f"{label} [{status}]"
        paths.append([run.column(c)[idx] for c in ("x", "y", "z")])
        fig.add_trace(go.Scatter3d(x=run.column("x")[idx], y=run.column("y")[idx], z=run.column("z")[idx],
                                   customdata=t, mode="lines", name=name, line={"color": color, "width": 4},
                                   hovertemplate=f"{html.escape(name)}<br>t %{{customdata:.2f}} s<br>x %{{x:.3f}} m"
                                                 "<br>y %{y:.3f} m<br>z %{z:.3f} m<extra></extra>"))
    scene = {"xaxis_title": "x [m]", "yaxis_title": "y [m]", "zaxis_title": "z [m]", "aspectmode": "data"}
    title = "Flown spirals and the reference (drag to rotate)"
    box = F.focus_box(ref, paths) if ref is not None else None
    if box is not None:  # a diverged path would shrink the others to a dot
        spans = [hi - lo for lo, hi in box]
        for (lo, hi), axis in zip(box, ("xaxis", "yaxis", "zaxis")):
            scene[axis] = {"range": [lo, hi], "title": f"{axis[0]} [m]"}
        scene["aspectmode"] = "manual"
        scene["aspectratio"] = {a: sp / max(spans) for a, sp in zip("xyz", spans)}
        title += "<br><sub>paths that diverged leave the view</sub>"
    fig.update_layout(height=620, margin={"l": 0, "r": 0, "t": 50, "b": 0}, legend={"x": 0.0, "y": 1.0},
                      title={"text": title, "x": 0.5}, scene=scene)
    return fig.to_html(include_plotlyjs=include_plotlyjs, full_html=False, div_id=div_id,
                       config={"displaylogo": False, "responsive": True})
