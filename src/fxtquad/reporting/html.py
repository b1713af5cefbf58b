"""The browsable report: every figure drawn once, and one self-contained ``report.html``.

:func:`write_figures` draws the standard figures of :mod:`.figures` for every controller
into ``out_dir/figures/``; :func:`write_html_report` writes ``out_dir/report.html``, which
opens offline: the PNGs are embedded as base64 data URIs, plotly.js is inlined once for
the interactive 3D view, and nothing is fetched from a network.

``results`` is the dict that ``fxtquad reproduce`` writes as ``results.json`` (SI units,
angles in rad); its sections ``table2``, ``fig13``, ``table3``, ``fixed_time`` and
``claims`` are each optional here: a missing one is shown as a short note. The report
shows angles in degrees. The paper's own numbers (``table2.paper``) are shown exactly as
printed (x, y, z in m; yaw in the paper's unit, which its text gives as deg).
"""

from __future__ import annotations

import base64
import html
import math
import os
import re
from pathlib import Path

import numpy as np

from . import figures as F

_DEG = 180.0 / math.pi
_PLOT_DIV = "spiral-3d"


# -- small helpers --------------------------------------------------------------------
def slug(name: str) -> str:
    """A file- and anchor-safe form of a controller or run label."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("_")
    return s or "run"


def _esc(v) -> str:
    return html.escape(str(v), quote=True)


def fmt(v, digits: int = 4, scale: float = 1.0) -> str:
    """A table cell: numbers to ``digits`` significant figures, None as a dash."""
    if v is None:
        return "\u2014"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float, np.floating, np.integer)):
        x = float(v) * scale
        if math.isnan(x):
            return "n/a"
        if math.isinf(x):
            return "\u221e" if x > 0 else "-\u221e"
        return f"{x:.{digits}g}"
    return str(v)


def _table(headers, rows, cls: str = "") -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in headers)
    body = []
    for row in rows:
        cells = []
        for c in row:
            if isinstance(c, tuple):  # (text, css class)
                cells.append(f'<td class="{_esc(c[1])}">{_esc(c[0])}</td>')
            else:
                cells.append(f"<td>{_esc(c)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    klass = f' class="{cls}"' if cls else ""
    return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _inline_md(text: str) -> str:
    s = _esc(text)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    s = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)
    s = re.sub(r"(?<![*\w])\*([^*\s][^*]*)\*(?!\w)", r"<em>\1</em>", s)
    return s


def markdown_to_html(text: str) -> str:
    """A small Markdown subset (headings, paragraphs, ``-``/``*``/``1.`` lists, bold,
    italics, inline code), escaped; enough for the interpretation notes."""
    out, para, items, kind = [], [], [], None

    def flush():
        nonlocal para, items, kind
        if para:
            out.append("<p>" + _inline_md(" ".join(para)) + "</p>")
            para = []
        if items:
            out.append(f"<{kind}>" + "".join(f"<li>{_inline_md(i)}</li>" for i in items) + f"</{kind}>")
            items, kind = [], None

    for raw in (text or "").splitlines():
        line = raw.strip()
        m_head = re.match(r"^(#{1,4})\s+(.*)$", line)
        m_ul = re.match(r"^[-*]\s+(.*)$", line)
        m_ol = re.match(r"^\d+[.)]\s+(.*)$", line)
        if not line:
            flush()
        elif m_head:
            flush()
            level = min(6, len(m_head.group(1)) + 3)
            out.append(f"<h{level}>{_inline_md(m_head.group(2))}</h{level}>")
        elif m_ul or m_ol:
            new_kind = "ul" if m_ul else "ol"
            if para or (kind and kind != new_kind):
                flush()
            kind = new_kind
            items.append((m_ul or m_ol).group(1))
        elif items and raw.startswith((" ", "\t")):
            items[-1] += " " + line
        else:
            if items:
                flush()
            para.append(line)
    flush()
    return "\n".join(out)


def _status_cell(status) -> tuple:
    s = str(status or "")
    return (s or "\u2014", "ok" if s == "completed" else "bad")


def _verdict_class(verdict: str) -> str:
    v = str(verdict).lower()
    if v in ("no", "not") or any(w in v for w in ("not ", "refut", "fail", "false", "contradict", "wrong")):
        return "bad"
    if any(w in v for w in ("confirm", "reproduc", "pass", "true", "holds", "support", "yes", "agree")):
        return "ok"
    return "warn"


# -- figures ------------------------------------------------------------------------------
def per_controller_stems(label: str) -> dict[str, str]:
    """The per-controller figure stems of the report: kind -> stem."""
    s = slug(label)
    return {"3d": f"spiral_3d_{s}", "errors": f"spiral_errors_{s}", "tracking": f"spiral_tracking_{s}",
            "forces": f"motor_forces_{s}"}


def write_figures(out_dir, results: dict, spiral_runs, step_runs, condition_runs=None) -> dict[str, Path]:
    """Draw every standard figure into ``out_dir/figures/`` (PNG and SVG).

    Parameters
    ----------
    out_dir : str or Path
        Report directory; figures go to its ``figures/`` subdirectory.
    results : dict
        The ``results.json`` dict (uses ``fig13.tolerance``, ``fixed_time`` and
        ``table3`` when present).
    spiral_runs : sequence of SimulationResult or RunData
        One spiral run per controller (Figs. 4-12, the overlay, motor forces).
    step_runs : sequence of SimulationResult or RunData
        The Fig. 13 x-step runs (with and without the integral term); may be empty.
    condition_runs : dict of str to list, optional
        "Beyond the paper": condition -> one run per controller (``beyond_<condition>``).

    Returns
    -------
    dict of str to Path
        Stem -> PNG path, in drawing order: per controller ``spiral_3d_<c>``,
        ``spiral_errors_<c>``, ``spiral_tracking_<c>``, ``motor_forces_<c>``; then
        ``errors_all``, ``step_x_integral``, ``fixed_time_settling``, ``compute_time``,
        ``beyond_<condition>``, ``beyond_observer_wind`` (each only when its data is there).
    """
    fig_dir = Path(out_dir) / "figures"
    jobs = []  # (stem, draw, args), drawn by F.save_all
    spiral_runs = list(spiral_runs)
    for run in spiral_runs:
        stems = per_controller_stems(F.run_label(run))
        for kind, draw in (("3d", F.fig_spiral_3d), ("errors", F.fig_spiral_errors),
                           ("tracking", F.fig_spiral_tracking), ("forces", F.fig_motor_forces)):
            jobs.append((stems[kind], draw, (run,)))
    if spiral_runs:
        jobs.append(("errors_all", F.fig_errors_all, (spiral_runs,)))
    step_runs = list(step_runs or [])
    if step_runs:
        tol = (results.get("fig13") or {}).get("tolerance")
        jobs.append(("step_x_integral", F.fig_step_x, (step_runs, tol)))
    ft = results.get("fixed_time") or {}
    if ft.get("rows"):
        jobs.append(("fixed_time_settling", F.fig_fixed_time_settling, (ft["rows"], ft.get("t_max") or {})))
    t3 = results.get("table3") or {}
    if t3.get("rows"):
        jobs.append(("compute_time", F.fig_compute_time, (t3["rows"], t3.get("paper"))))
    conds = (results.get("beyond_the_paper") or {}).get("conditions") or {}
    for cname, runs in (condition_runs or {}).items():
        title = f"Spiral, {cname}: " + (conds.get(cname) or {}).get("title", cname)
        jobs.append((f"beyond_{slug(cname)}", F.fig_condition, (runs, title)))
    for run in (condition_runs or {}).get(OBSERVER_FIGURE[0], []):  # issue 13: estimate vs truth under wind
        if run.controller == OBSERVER_FIGURE[1] and F.has_estimate(run):
            title = f"{run.controller} on {OBSERVER_FIGURE[0]}: force estimate vs applied force (seed 0)"
            jobs.append(("beyond_observer_wind", F.fig_estimate_vs_truth, (run, title)))
    return F.save_all(jobs, fig_dir)


_CAPTIONS = {
    "spiral_3d_": "3D tracking of the spiral (eq. 79), reference vs flown: {c} (cf. paper Figs. 4, 7, 10)",
    "spiral_errors_": "Errors of x, y, z [m] and yaw [deg] over time: {c} (cf. paper Figs. 5, 8, 11)",
    "spiral_tracking_": "x, y, z [m] and roll, pitch, yaw [deg] with their references: {c} "
                        "(cf. paper Figs. 6, 9, 12)",
    "motor_forces_": "Motor forces F1..F4 [N] with the feasible band [0, limit] shaded: {c}",
}
#: (condition, controller) of the estimate-vs-truth figure.
OBSERVER_FIGURE = ("wind-limited", "fxt-ibs-sat-do")
_FIXED_CAPTIONS = {
    "beyond_observer_wind": "Disturbance observer under 3 m/s mean wind + moderate Dryden turbulence on "
                            "paper-limited: force estimate dhat_x, dhat_y, dhat_z against the force the plant "
                            "applied (drag + external) [N]",
    "errors_all": "All controllers' errors overlaid: position-error norm (log) and per axis",
    "step_x_integral": "The 1 m step in x, with and without the integral term (cf. paper Fig. 13)",
    "fixed_time_settling": "Settling time vs initial error, with each controller's fixed-time bound T_max",
    "compute_time": "Per-step compute time per controller, compiled and pure Python (cf. paper Table 3)",
}
_SECTION_OF = {"step_x_integral": "fig13", "compute_time": "table3", "fixed_time_settling": "fixed-time"}


def _caption(stem: str) -> str:
    if stem in _FIXED_CAPTIONS:
        return _FIXED_CAPTIONS[stem]
    if stem.startswith("beyond_"):
        return f"Beyond the paper, {stem[len('beyond_'):]}: position-error norm and tilt of every controller"
    for prefix, text in _CAPTIONS.items():
        if stem.startswith(prefix):
            return text.format(c=stem[len(prefix):])
    return stem


def _figure_html(stem: str, png: Path, out_dir: Path) -> str:
    anchor = f"fig-{slug(stem)}"
    cap = _esc(_caption(stem))
    png = Path(png)
    if not png.is_file():
        return f'<figure id="{anchor}"><p class="note">Figure {_esc(stem)} was not written ({_esc(png)}).</p></figure>'
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    links = ""
    svg = png.with_suffix(".svg")
    if svg.is_file():
        rel = Path(os.path.relpath(svg, out_dir)).as_posix()
        links = f' <a class="svg" href="{_esc(rel)}">SVG</a>'
    return (f'<figure id="{anchor}"><img alt="{cap}" src="data:image/png;base64,{data}">'
            f"<figcaption><a href=\"#{anchor}\">{_esc(stem)}</a>: {cap}{links}</figcaption></figure>")


# -- interactive 3D ----------------------------------------------------------------------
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


# -- sections ---------------------------------------------------------------------------
def _missing(what: str) -> str:
    return f'<p class="note">{_esc(what)}: not in the results; section skipped.</p>'


def _section_table2(t2: dict) -> str:
    if not t2:
        return _missing("Table 2 (spiral tracking errors)")
    parts = [f"<p>Scenario <code>{_esc(t2.get('scenario', 'spiral'))}</code>. Errors e = reference - actual; "
             "RMS over the whole run (and after the transient window); yaw in degrees.</p>"]
    paper = t2.get("paper") or {}
    rows = t2.get("rows") or []
    heads = ["controller", "status", "x RMS [m]", "y RMS [m]", "z RMS [m]", "yaw RMS [deg]",
             "paper x", "paper y", "paper z", "paper yaw"]
    body = []
    for r in rows:
        m = r.get("metrics") or {}
        p = paper.get((t2.get("paper_row_for") or {}).get(r.get("controller"), "")) or {}
        ok = r.get("status") == "completed"  # a diverged run's statistics cover only its first steps
        cells = ([fmt(m.get("x_rms")), fmt(m.get("y_rms")), fmt(m.get("z_rms")), fmt(m.get("yaw_rms"), scale=_DEG)]
                 if ok else ["—"] * 4)
        body.append([r.get("controller", ""), _status_cell(r.get("status")), *cells,
                     fmt(p.get("x")), fmt(p.get("y")), fmt(p.get("z")), fmt(p.get("yaw"))])
    for name, p in paper.items():  # paper rows we did not fly
        if name not in {r.get("controller") for r in rows}:
            body.append([name, ("not flown", "warn"), "", "", "", "", fmt(p.get("x")), fmt(p.get("y")),
                         fmt(p.get("z")), fmt(p.get("yaw"))])
    parts.append('<h3 id="table2-main">Measured vs paper</h3>')
    parts.append(_table(heads, body) if body else _missing("Table 2 rows"))
    parts.append('<p class="small">Paper columns are Table 2 as printed (x, y, z in m; yaw in the paper\'s '
                 "unit, which its text gives in deg); the paper does not say which statistic it reports.</p>")
    heads2 = ["controller", "x RMS after [m]", "y RMS after [m]", "z RMS after [m]", "yaw RMS after [deg]",
              "x max [m]", "y max [m]", "z max [m]", "settling (pos.) [s]", "max tilt [deg]",
              "F min [N]", "F max [N]", "outside [0, F limit] [%]"]
    body2 = []
    for r in rows:
        m = r.get("metrics") or {}
        if r.get("status") != "completed":
            body2.append([r.get("controller", "")] + [f"{r.get('status')}: {r.get('message', '')}"]
                         + [""] * 11)
            continue
        body2.append([r.get("controller", ""), fmt(m.get("x_rms_after")), fmt(m.get("y_rms_after")),
                      fmt(m.get("z_rms_after")), fmt(m.get("yaw_rms_after"), scale=_DEG), fmt(m.get("x_max")),
                      fmt(m.get("y_max")), fmt(m.get("z_max")), fmt(m.get("settling_time_position")),
                      fmt(m.get("max_tilt"), scale=_DEG), fmt(m.get("motor_force_min")),
                      fmt(m.get("motor_force_max")), fmt(m.get("infeasible_share"), scale=100.0)])
    if body2:
        transient = next((r["metrics"].get("transient") for r in rows if r.get("metrics")), None)
        parts.append(f'<h3 id="table2-more">Further metrics</h3><p class="small">"after" = t &ge; '
                     f"{_esc(fmt(transient))} s; settling to the settling tolerance on |e_xyz|.</p>")
        parts.append(_table(heads2, body2))
    msgs = [(r.get("controller", ""), r.get("message", "")) for r in rows if r.get("status") != "completed"]
    if msgs:
        parts.append("<ul>" + "".join(f"<li><strong>{_esc(c)}</strong>: {_esc(msg)}</li>" for c, msg in msgs)
                     + "</ul>")
    if t2.get("interpretation"):
        parts.append('<h3 id="table2-interpretation">Interpretation</h3>' + markdown_to_html(t2["interpretation"]))
    return "\n".join(parts)


def _section_fig13(f13: dict) -> str:
    if not f13:
        return _missing("Fig. 13 (step with and without the integral term)")
    rows = [[r.get("controller", ""), _status_cell(r.get("status")), fmt(r.get("settling_time")),
             fmt(r.get("paper_settling_time")), fmt(r.get("overshoot")),
             "" if r.get("status") == "completed" else r.get("message", "")] for r in f13.get("rows") or []]
    return (f"<p>Settling time of x to within {_esc(fmt(f13.get('tolerance')))} m of the 1 m step "
            "(paper: 3.4 s before and 7.4 s after the simplification).</p>"
            + (_table(["controller", "status", "settling time [s]", "paper [s]", "overshoot [m]", "note"], rows)
               if rows else _missing("Fig. 13 rows")))


def _section_table3(t3: dict) -> str:
    if not t3:
        return _missing("Table 3 (compute time per step)")
    paper = t3.get("paper") or {}
    rows = [[r.get("controller", ""), fmt(r.get("compiled_us")), fmt(r.get("python_us"))]
            for r in t3.get("rows") or []]
    parts = [_table(["controller", "compiled [us/step]", "pure Python [us/step]"], rows) if rows
             else _missing("Table 3 rows")]
    if paper:
        w, wo = paper.get("with_integral_ms"), paper.get("without_integral_ms")
        parts.append("<p>Paper (Table 3, as printed): with integral terms "
                     f"{_esc(fmt(w))} ms = {_esc(fmt(w, scale=1e3))} us, "
                     f"without {_esc(fmt(wo))} ms = {_esc(fmt(wo, scale=1e3))} us per step.</p>")
    if t3.get("call_overhead_us") is not None:
        parts.append(f"<p>Call overhead of the timing harness: {_esc(fmt(t3['call_overhead_us']))} us per call.</p>")
    if t3.get("ratio_with_without") is not None:
        pr = None
        if paper.get("with_integral_ms") and paper.get("without_integral_ms"):
            pr = paper["with_integral_ms"] / paper["without_integral_ms"]
        parts.append(f"<p>Measured ratio with / without integral term: {_esc(fmt(t3['ratio_with_without']))}"
                     + (f" (paper: {_esc(fmt(pr))})" if pr else "") + ".</p>")
    return "\n".join(parts)


def _section_fixed_time(ft: dict) -> str:
    if not ft:
        return _missing("Fixed-time convergence sweep")
    t_max = ft.get("t_max") or {}
    rows = ft.get("rows") or []
    summary = []
    for c in dict.fromkeys([r.get("controller") for r in rows] + list(t_max)):
        st = [F._num(r.get("settling_time")) for r in rows if r.get("controller") == c]
        worst = max(st) if st else None
        bound = t_max.get(c)
        ok = None if worst is None or bound is None else worst <= float(bound)
        summary.append([c, fmt(bound), fmt(worst), str(len(st)),
                        ("\u2014", "warn") if ok is None else (("yes", "ok") if ok else ("no", "bad"))])
    parts = [f"<p>Settling to within {_esc(fmt(ft.get('tolerance')))} m from a range of initial errors; "
             "a fixed-time law should settle within its bound T_max whatever the initial error.</p>",
             _table(["controller", "T_max [s]", "worst settling [s]", "runs", "within T_max"], summary)]
    if rows:
        tilt = any("max_tilt_deg" in r for r in rows)
        detail = [[r.get("controller", ""), r.get("direction", ""), fmt(r.get("e0")), fmt(r.get("settling_time")),
                   _status_cell(r.get("status"))] + ([fmt(r.get("max_tilt_deg"))] if tilt else []) for r in rows]
        heads = ["controller", "direction", "e0 [m]", "settling time [s]", "status"]
        heads += ["max tilt [deg]"] if tilt else []
        parts.append(f"<details><summary>All {len(rows)} runs</summary>" + _table(heads, detail) + "</details>")
    return "\n".join(parts)


def _section_sensitivity(ps: dict) -> str:
    if not ps:
        return _missing("Sensitivity of the paper's law to the alpha' filter")
    rows = [[r.get("controller", ""), fmt(r.get("filter_tau")), _status_cell(r.get("status")),
             fmt(r.get("fail_time")), r.get("message", "")] for r in ps.get("rows") or []]
    return ("<p>The paper never says how the derivative of its virtual controls is obtained (erratum E15); "
            "here the law flies the spiral with first-order filters of several time constants.</p>"
            + _table(["law", "filter tau [s]", "status", "at t [s]", "message"], rows))


def _section_beyond(bp: dict) -> str:
    if not bp.get("rows"):
        return _missing("Beyond the paper")
    from ..metrics import FAIL_DISTANCE
    from .tables import TABLE_HEADER, condition_heading, condition_rows

    parts = [f"<p>{_inline_md(bp.get('summary', ''))}</p>"] if bp.get("summary") else []
    for cname, cond in bp["conditions"].items():
        rows = condition_rows(bp, cname, lambda v, kind: fmt(v, 4 if kind == "m" else 3))
        parts.append(f"<h3>{_esc(condition_heading(cname, cond))}</h3>" + _table(TABLE_HEADER, rows))
    parts.append(f'<p class="note">Survived: completed every seed with the position error never above '
                 f"{FAIL_DISTANCE:g} m. Statistics of failed flights are not shown.</p>")
    wt = (bp.get("observer") or {}).get("wind_target") or {}
    if wt.get("met") is not None:  # issue 13: the disturbance observer's wind target
        verdict = "met" if wt["met"] else f"not met ({wt['why_not']})"
        parts.append(f"<h3>With a disturbance observer</h3><p>Wind target on {_esc(wt['condition'])}: "
                     f"{_esc(wt['do'])} {fmt(wt['rms_do'], 4)} m against {_esc(wt['base'])} "
                     f"{fmt(wt['rms_base'], 4)} m (ratio {wt['ratio']:.2f}, required {wt['required_ratio']:g}); "
                     f"best other controller {fmt(wt['best_other_rms'], 4)} m: <b>{_esc(verdict)}</b>.</p>")
        rows = [[p["condition"], p["do"], fmt(p["rms_do"], 4), p["base"], fmt(p["rms_base"], 4), fmt(p["ratio"], 3)]
                for p in bp["observer"].get("pairs", [])]
        parts.append(_table(["condition", "with observer", "RMS after [m]", "base law", "RMS after [m]",
                             "base / with"], rows))
    return "".join(parts)


def _section_claims(claims) -> str:
    if not claims:
        return _missing("Claims audit")
    rows = [[c.get("claim", ""), c.get("measured", ""), (c.get("verdict", ""), _verdict_class(c.get("verdict", ""))),
             c.get("reason", "")] for c in claims]
    return _table(["claim (paper)", "measured", "verdict", "reason"], rows, cls="claims")


_CSS = """
body{margin:0;font-family:-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;font-size:14px;color:#222;background:#fff}
nav{position:fixed;top:0;left:0;bottom:0;width:250px;overflow-y:auto;background:#f4f5f7;border-right:1px solid #ddd;
padding:12px 10px;box-sizing:border-box;font-size:12px}
nav ul{list-style:none;padding-left:10px;margin:2px 0}nav>ul{padding-left:0}nav li{margin:2px 0}
nav a{color:#1a4f8b;text-decoration:none}nav a:hover{text-decoration:underline}
main{margin-left:250px;padding:14px 26px;max-width:1300px}
h1{font-size:22px;margin:6px 0}h2{border-bottom:2px solid #1a4f8b;padding-bottom:3px;margin-top:34px}
table{border-collapse:collapse;margin:8px 0 14px;font-size:12.5px}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#e8ecf2}
td:first-child,th:first-child{text-align:left}
table.claims td,table.claims th{text-align:left;vertical-align:top}
td.ok{background:#e3f4e1}td.bad{background:#fbe3e1}td.warn{background:#fdf3d8}
figure{margin:12px 0 22px}figure img{max-width:min(100%,960px);border:1px solid #eee}
figcaption{font-size:12px;color:#555}.note{color:#8a5a00;font-style:italic}.small{font-size:12px;color:#555}
code{background:#f0f0f0;padding:0 3px;border-radius:3px}
"""


def write_html_report(out_dir, results: dict, figures: dict, spiral_runs, extra_sections=()) -> Path:
    """Write one self-contained ``out_dir/report.html`` (opens offline).

    Parameters
    ----------
    out_dir : str or Path
        Report directory (created if needed).
    results : dict
        The ``results.json`` dict that ``fxtquad reproduce`` writes; a missing
        section gets a note.
    figures : dict of str to Path
        Stem -> PNG path, as :func:`write_figures` returns; each is embedded (base64)
        with an ``id="fig-<stem>"`` anchor and listed in the table of contents.
    spiral_runs : sequence of SimulationResult or RunData
        Runs for the interactive 3D view (plotly.js inlined, <= MAX_3D_POINTS per trace).
    extra_sections : sequence of (str, str, str)
        Further sections ``(id, title, html)`` rendered by the experiments that own them
        (e.g. :func:`fxtquad.experiments.saturation.html_section`), appended in order.

    Returns
    -------
    Path
        The written ``report.html``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = results or {}
    figures = {str(k): Path(v) for k, v in (figures or {}).items()}

    by_section: dict[str, list[str]] = {"table2": [], "fig13": [], "table3": [], "fixed-time": [], "other": []}
    spiral_prefixes = tuple(_CAPTIONS)
    by_section["beyond"] = []
    for stem in figures:
        if stem.startswith("beyond_"):
            by_section["beyond"].append(stem)
        elif stem in _SECTION_OF:
            by_section[_SECTION_OF[stem]].append(stem)
        elif stem == "errors_all" or stem.startswith(spiral_prefixes):
            by_section["table2"].append(stem)
        else:
            by_section["other"].append(stem)
    # Table 2 figures: the overlay first, then grouped per controller
    by_section["table2"].sort(key=lambda s: (s != "errors_all",))

    spiral_runs = list(spiral_runs or [])
    view = (plotly_spiral_3d(spiral_runs, include_plotlyjs=True) if spiral_runs
            else '<p class="note">No spiral runs given; interactive view skipped.</p>')

    sections = [
        ("view-3d", "Interactive 3D view of the spirals", view),
        ("claims", "Claims audit", _section_claims(results.get("claims"))),
        ("table2", "Table 2: spiral tracking errors (Figs. 4-12)", _section_table2(results.get("table2") or {})),
        ("fig13", "Fig. 13: step with and without the integral term", _section_fig13(results.get("fig13") or {})),
        ("table3", "Table 3: compute time per step", _section_table3(results.get("table3") or {})),
        ("fixed-time", "Fixed-time convergence", _section_fixed_time(results.get("fixed_time") or {})),
        ("sensitivity", "The paper's law against the alpha' filter",
         _section_sensitivity(results.get("paper_sensitivity") or {})),
        ("beyond", "Beyond the paper: realistic motors, wind, sensors, model error, disturbance",
         _section_beyond(results.get("beyond_the_paper") or {})),
    ]
    from . import rigid_body as _rb  # beyond the paper: the rigid-body plant
    sections.append((_rb.ANCHOR, _rb.TITLE, _rb.section_html(results.get(_rb.RESULTS_KEY))))
    sections += [tuple(sec) for sec in extra_sections]  # (id, title, html) rendered by the experiment itself
    if by_section["other"]:
        sections.append(("other", "Other figures", ""))

    toc, body = [], []
    for sid, title, content in sections:
        stems = by_section.get(sid, [])
        figs_html = "".join(_figure_html(s, figures[s], out) for s in stems)
        if stems and sid != "other":
            figs_html = f'<h3 id="{sid}-figures">Figures</h3>' + figs_html
        body.append(f'<section id="{sid}"><h2>{_esc(title)}</h2>{content}{figs_html}</section>')
        sub = "".join(f'<li><a href="#fig-{slug(s)}">{_esc(s)}</a></li>' for s in stems)
        toc.append(f'<li><a href="#{sid}">{_esc(title)}</a>' + (f"<ul>{sub}</ul>" if sub else "") + "</li>")

    controllers = results.get("controllers") or [F.run_label(r) for r in spiral_runs]
    head = (f"<h1>fxtquad: fixed-time integral backstepping, reproduced</h1>"
            f'<p class="small">fxtquad {_esc(results.get("fxtquad_version", "?"))}; generated '
            f'{_esc(results.get("generated", "?"))}; controllers: {_esc(", ".join(map(str, controllers)))}. '
            "Units: SI; angles shown in degrees."
            + (f" Simulations took {_esc(fmt(results['simulation_seconds'], 3))} s."
               if isinstance(results.get("simulation_seconds"), (int, float)) else "") + "</p>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>fxtquad report</title><style>{_CSS}</style></head><body>"
            f'<nav id="toc"><strong>Contents</strong><ul>{"".join(toc)}</ul></nav>'
            f"<main>{head}{''.join(body)}</main></body></html>\n")
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    return path
