"""What ``fxtquad tune`` writes: gains.toml per study, tuning.json, and an offline report.html.

* ``DIR/<controller>[/<vehicle>]/gains.toml`` -- the best trial's complete gains table as flat
  keys (``fxtquad run --gains FILE`` loads it), its provenance in comment lines;
* ``DIR/tuning.json`` -- budget, seed, objective (its hash), the command, and per study: the
  number of tuned parameters, trials, flights, drone-steps and wall time, default and tuned
  cost on train and test, the best gains, the history and the parameter importances;
* ``DIR/report.html`` -- the same per study with its optimisation history (each trial's cost
  and the best so far: the convergence plot) and its parameter importances (plotly, inlined
  once: opens offline).

Each file is written whole (a temporary sibling renamed into place).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

from .. import __version__
from ..control.tuned import LAST_THIRD_SHARE  # defined beside the shipped sets it judges; re-exported here
from ..jsonsafe import json_safe
from ..reporting.format import num

#: A study has flattened at the first trial whose best-so-far cost is within this share of the final best.
FLAT_SHARE = 0.01


def _write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole: a temporary sibling, flushed, renamed into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def convergence(values) -> dict:
    """Best-so-far of a study's trial costs, where it last improved and where it flattened.

    ``flattened_at``: the first trial whose best-so-far is within :data:`FLAT_SHARE` of the
    final best (relative; absolute 1e-12 for a best of 0). ``last_third_gain``: how much the
    best fell over the last third of the trials, ``1 - best(end) / best(2/3)``; ``converged``:
    that gain is below :data:`LAST_THIRD_SHARE`.
    """
    best, run = math.inf, []
    last = 0
    for i, v in enumerate(values):
        if v < best:
            best, last = v, i
        run.append(best)
    final = run[-1] if run else math.nan
    tol = FLAT_SHARE * abs(final) + 1e-12
    flat = next((i for i, b in enumerate(run) if b <= final + tol), len(run) - 1)
    gain = math.nan
    if run:
        at = run[max(0, (2 * len(run)) // 3 - 1)]
        gain = 1.0 - final / at if at > 0 else 0.0
    return {"best_so_far": run, "last_improvement": last, "flattened_at": flat, "trials": len(values),
            "last_third_gain": gain, "converged": bool(gain < LAST_THIRD_SHARE)}


def importances(study_result) -> dict:
    """PED-ANOVA importances (Optuna's, deterministic, no scikit-learn) of the tuned parameters over
    the study's trials ({} when undefined)."""
    from .runner import _history, _optuna
    from .space import distributions

    optuna = _optuna()
    trials = study_result.trials
    if len(trials) < 3 or len({t.value for t in trials}) < 2:
        return {}
    mem = _history(trials, distributions(study_result.space))
    try:
        ev = optuna.importance.PedAnovaImportanceEvaluator()
        return {k: float(v) for k, v in optuna.importance.get_param_importances(mem, evaluator=ev).items()}
    except (RuntimeError, ValueError, ZeroDivisionError):
        return {}


def study_summary(res, outcome) -> dict:
    """One study's entry of tuning.json."""
    from .runner import gains_of, study_name

    trials = res.trials
    values = [t.value for t in trials]
    train = [t.user_attrs["train"] for t in trials]
    default_train, best_train = train[0], res.best.user_attrs["train"]
    out = {"study": study_name(res.controller, res.vehicle), "controller": res.controller, "vehicle": res.vehicle,
           "gains_file": str(Path(res.subdir) / "gains.toml"),
           "n_params": len(res.space), "params": {n: p.range_text() for n, p in res.space.items()},
           "trials": len(trials), "complete": res.complete,
           "flights_per_trial": default_train["flights"], "flights": sum(a["flights"] for a in train),
           "drone_steps": sum(a["steps"] for a in train),
           "wall_time": sum(t.user_attrs.get("seconds", 0.0) for t in trials),
           "history": values, **convergence(values)}
    if not res.complete:
        return out
    default = gains_of(res.controller, {})
    best = gains_of(res.controller, res.best.params)
    tr_d, tr_t = default_train["cost"], best_train["cost"]
    te_d, te_t = res.test_default.cost, res.test_best.cost
    out.update({
        "best_trial": res.best.number,
        "default": {"train": tr_d, "test": te_d, "train_flights": default_train, "test_flights": res.test_default.as_dict()},
        "tuned": {"train": tr_t, "test": te_t, "train_flights": best_train, "test_flights": res.test_best.as_dict()},
        "test_improvement": (1.0 - te_t / te_d) if te_d > 0 else math.nan,
        "tuned_beats_default_on_test": bool(te_t < te_d),
        "default_gains": default, "best_gains": best,
        "tuned_params": {n: res.best.params[n] for n in res.space},
        "importances": importances(res),
    })
    return out


def summary(outcome) -> dict:
    """tuning.json's content."""
    return {"format": "fxtquad-tuning/1", "fxtquad_version": __version__, "command": outcome.command,
            "objective": outcome.objective.describe(), "budget": outcome.budget, "seed": outcome.seed,
            "complete": outcome.complete, "interrupted": outcome.interrupted,
            "studies": [study_summary(s, outcome) for s in outcome.studies]}


def gains_toml(entry: dict, data: dict) -> str:
    """A study's gains.toml: provenance as comments, then the complete gains table (flat keys)."""
    import tomli_w

    obj = data["objective"]
    lines = [f"# fxtquad tune: gains of {entry['controller']} tuned on objective {obj['name']!r}"
             + (f", vehicle {entry['vehicle']}" if entry["vehicle"] else "")
             + f" (objective hash {obj['hash'][:16]})",
             f"# command: {data['command'] or 'fxtquad.tuning.tune'}",
             f"# seed {data['seed']}, budget {data['budget']} trials, best trial {entry['best_trial']}, "
             f"fxtquad {data['fxtquad_version']}; {entry['n_params']} parameters tuned",
             f"# {obj['cost']} ({obj['aggregate']}): train default {num(entry['default']['train'], '.6g')}, tuned "
             f"{num(entry['tuned']['train'], '.6g')}; test default {num(entry['default']['test'], '.6g')}, tuned "
             f"{num(entry['tuned']['test'], '.6g')}"]
    return "\n".join(lines) + "\n" + tomli_w.dumps(entry["best_gains"])


def write_outputs(out_dir, outcome) -> dict:
    """Write every output of a tuning run into ``out_dir``; returns tuning.json's content."""
    out = Path(out_dir)
    data = summary(outcome)
    for entry in data["studies"]:
        if entry["complete"]:
            _write(out / entry["gains_file"], gains_toml(entry, data))
    _write(out / "tuning.json", json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n")
    _write(out / "report.html", report_html(data))
    return data


# --------------------------------------------------------------------- report.html
def _history_figure(entry: dict, include_js: bool) -> str:
    import plotly.graph_objects as go

    vals = entry["history"]
    xs = list(range(len(vals)))
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=xs, y=vals, mode="markers", name="trial cost", marker={"size": 4}))
    fig.add_trace(go.Scatter(x=xs, y=entry["best_so_far"], mode="lines", name="best so far", line={"shape": "hv"}))
    flat = entry["flattened_at"]
    fig.add_vline(x=flat, line_dash="dot", annotation_text=f"within {num(FLAT_SHARE, '.0%')} of the final best")
    fig.update_layout(title=f"{entry['study']}: optimisation history", xaxis_title="trial (0 = default gains)",
                      yaxis_title="cost", yaxis_type="log", height=330, margin={"l": 60, "r": 20, "t": 40, "b": 40})
    return fig.to_html(include_plotlyjs=include_js, full_html=False, div_id=f"hist-{entry['study']}",
                       config={"displaylogo": False})


def _importance_figure(entry: dict) -> str:
    import plotly.graph_objects as go

    imp = entry.get("importances") or {}
    if not imp:
        return "<p class=\"small\">Importances undefined (too few distinct costs).</p>"
    names = list(imp)[::-1]
    fig = go.Figure(go.Bar(x=[imp[n] for n in names], y=names, orientation="h"))
    fig.update_layout(title=f"{entry['study']}: parameter importances (PED-ANOVA)", height=max(220, 22 * len(names)),
                      margin={"l": 120, "r": 20, "t": 40, "b": 30})
    return fig.to_html(include_plotlyjs=False, full_html=False, div_id=f"imp-{entry['study']}",
                       config={"displaylogo": False})


def report_document(data: dict):
    """The report as a :class:`~fxtquad.reporting.document.Document` and its figures (plotly fragments)."""
    from ..reporting.document import Chapter, Document, Figure, Markdown
    from ..reporting.format import Table

    obj = data["objective"]
    head = ["study", "parameters", "trials", "flights", "drone-steps", "wall [s]", "train: default", "tuned",
            "test: default", "tuned", "test change", "flat at trial", "best fell in the last third"]
    rows = []
    for e in data["studies"]:
        if not e["complete"]:
            rows.append([f"`{e['study']}`", str(e["n_params"]), str(e["trials"]), str(e["flights"]),
                         str(e["drone_steps"]), num(e["wall_time"], ".3g"), "unfinished", "", "", "", "", "", ""])
            continue
        rows.append([f"`{e['study']}`", str(e["n_params"]), str(e["trials"]), str(e["flights"]), str(e["drone_steps"]),
                     num(e["wall_time"], ".3g"), num(e["default"]["train"]), num(e["tuned"]["train"]),
                     num(e["default"]["test"]), num(e["tuned"]["test"]), f"{num(-100 * e['test_improvement'], '.3g')} %",
                     str(e["flattened_at"]), f"{num(100 * e['last_third_gain'], '.2g')} %"])
    chapters = [Chapter("summary", "Default against tuned gains, every study", [Table(head, rows)])]
    figures = {}
    js = True
    for e in data["studies"]:
        sid = re.sub(r"[^A-Za-z0-9._-]+", "_", e["study"])
        blocks = [Markdown(f"{e['n_params']} tuned parameters (ranges: "
                           + ", ".join(f"`{k}` {v}" for k, v in e["params"].items()) + f"); {e['trials']} trials of "
                           f"{e['flights_per_trial']} flights ({e['drone_steps']} drone-steps, "
                           f"{num(e['wall_time'], '.3g')} s of wall time); best so far last improved at trial "
                           f"{e['last_improvement']}, within {num(FLAT_SHARE, '.0%')} of the final best from trial "
                           f"{e['flattened_at']}; over the last third of the trials it fell by "
                           f"{num(100 * e['last_third_gain'], '.2g')} %.", css="small")]
        stems = [f"history-{sid}"]
        figures[stems[0]] = Figure(stems[0], "optimisation history (cost of every trial, best so far)",
                                   html=_history_figure(e, js))
        js = False
        if e["complete"]:
            d, t = e["default"], e["tuned"]
            blocks.append(Table(["gains", "train cost", "failed", "constraint broken", "test cost", "failed",
                                 "constraint broken"],
                                [[lab, num(x["train"]), str(x["train_flights"]["failed"]),
                                  str(x["train_flights"]["violated"]), num(x["test"]), str(x["test_flights"]["failed"]),
                                  str(x["test_flights"]["violated"])]
                                 for lab, x in (("default", d), (f"tuned (trial {e['best_trial']})", t))]))
            blocks.append(Table(["parameter", "default", "tuned"],
                                [[f"`{k}`", num(e["default_gains"][k], ".5g"), num(v, ".5g")]
                                 for k, v in e["tuned_params"].items()]))
            stems.append(f"importance-{sid}")
            figures[stems[1]] = Figure(stems[1], "parameter importances (PED-ANOVA)", html=_importance_figure(e))
        chapters.append(Chapter(f"study-{sid}", e["study"], blocks, stems))
    cons = ", ".join(f"`{k}` <= {num(v, 'g')}" for k, v in obj["constraints"].items()) or "none"
    intro = [Markdown(f"{obj['description']}. Cost: `{obj['cost']}` ({obj['aggregate']} over the flights); failed "
                      f"flight {num(obj['failure_cost'])} or more; constraints: {cons}. Budget {data['budget']} trials "
                      f"per study (trial 0: the default gains), seed {data['seed']}, objective hash "
                      f"`{obj['hash'][:12]}`, fxtquad {data['fxtquad_version']}. Command: `{data['command']}`.",
                      css="small")]
    doc = Document(f"fxtquad tune: objective {obj['name']}", intro, chapters, page_title=f"fxtquad tune {obj['name']}")
    return doc, figures


def report_html(data: dict) -> str:
    """The report page (offline: plotly.js inlined once), through the package's one renderer."""
    from ..reporting.document import render_html

    doc, figures = report_document(data)
    return render_html(doc, figures)


__all__ = ["FLAT_SHARE", "LAST_THIRD_SHARE", "convergence", "gains_toml", "importances", "report_document", "report_html", "study_summary", "summary",
           "write_outputs"]
