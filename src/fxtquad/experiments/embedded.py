"""On the flight computer: every exportable law built and run for a Cortex-M4F (docs/export-c.md).

:func:`run_law` measures one law (:func:`fxtquad.codegen.cortex_m4.report`: instructions per
step counted under QEMU, flash, RAM, stack, double-precision calls, float error, the closed
loop of the float build) beside the host's compiled kernel's ns per step; :func:`run_all`
does it for every exportable controller of the registry (a plugin or a later built-in is
covered without a list to update); :func:`table` and :func:`targets` make the docs table
and the verdicts; :func:`section_run` / :func:`content` are the report's section, which
measures the paper's law only (its cost stays small) and says why when the ARM tools are
absent.
"""

from __future__ import annotations

import statistics
import time

from ..reporting.document import Markdown
from ..reporting.format import Cell, Table, num
from . import paper_values as paper
from .base import Outcome, Section

#: Results key and report heading of the section.
RESULTS_KEY = "embedded"
TITLE = "On the flight computer: the paper's law on a Cortex-M4F"
#: The section's law (the report measures only this one; ``benchmarks/bench_export_m4f.py`` all).
SECTION_CONTROLLER = "fxt-ibs"
#: Targets (docs/export-c.md): instructions per step of fxt-ibs' float -O2 build and of every law,
#: fxt-ibs' flash [bytes], the float build's error against the host's double law.
TARGET_FXT_IBS_INSTRUCTIONS = 1500
TARGET_FXT_IBS_FLASH = 4096
TARGET_INSTRUCTIONS = 5000
TARGET_FLOAT_REL_ERROR = 1e-5


def host_ns(ctrl, result, model, rounds: int = 5, passes: int = 20) -> float:
    """Median ns per call of the host's compiled kernel (process CPU time) over 1000 rows of ``result``."""
    import numpy as np

    from .timing import _call_many, _samples

    X, XC, R, T = _samples(result, 1000, ctrl.measured)
    g = np.ascontiguousarray(ctrl.params(model), float)
    _call_many(ctrl.kernel, X, XC, R, T, g, 1)
    times = []
    for _ in range(rounds):
        t0 = time.process_time()
        _call_many(ctrl.kernel, X, XC, R, T, g, passes)
        times.append((time.process_time() - t0) / (passes * len(X)) * 1e9)
    return statistics.median(times)


def run_law(name: str, *, loop: bool | int = True, labels=None, work=None, lockstep: bool = False) -> dict:
    """:func:`~fxtquad.codegen.cortex_m4.report` of one controller (default gains, preset ``paper``),
    with ``host_ns_per_step`` (:func:`host_ns`) and ``seconds`` (wall time of the measurement)."""
    from ..codegen import cortex_m4
    from ..control import make_controller

    t0 = time.perf_counter()
    ctrl = make_controller(name)
    flight = cortex_m4.flight_for(ctrl)
    rep = cortex_m4.report(ctrl, loop=loop, labels=labels or cortex_m4.BUILDS, work=work, flight=flight,
                           lockstep=lockstep)
    rep["host_ns_per_step"] = host_ns(ctrl, flight[0], flight[2])
    rep["seconds"] = time.perf_counter() - t0
    return rep


def run_all(names=None, *, loop: bool = True, workers: int | None = None, on_result=None) -> list[dict]:
    """:func:`run_law` for every exportable controller (default: all of the registry), on every core.

    A law that fails to build or run (a warning in its float build is an error) gives
    ``{"controller": name, "error": message}`` instead of stopping the others.
    """
    from .._parallel import fork_map
    from ..codegen.cortex_m4 import exportable_controllers
    from ..errors import InputError, one_line

    def one(name):
        try:
            return run_law(name, loop=loop)
        except InputError as err:
            return {"controller": name, "error": one_line(str(err))}

    return fork_map(one, names or exportable_controllers(), workers=workers, on_result=on_result)


def _worst_loop(rep: dict):
    """Largest closed-loop relative RMS difference over the judged flights with a nonzero RMS (None: none)."""
    rels = [r["rel_diff"] for r in rep.get("closed_loop", []) if r["judged"] and r["rel_diff"] is not None]
    return max(rels) if rels else None


def table(reports: list[dict]) -> Table:
    """The docs table: per law its counts, sizes, stack, float error and closed loop, with the paper's figure."""
    paper_us = paper.TABLE3["with_integral_ms"] * 1e3
    header = ["controller", "float -O2 instr./step (max)", "float -Os", "double -O2", "est. µs at 168 MHz",
              "flash -O2 / -Os [B]", "RAM [B]", "stack [B]", "double calls (float)", "float error",
              "float error, float inputs", "closed loop", "host ns/step", "paper Table 3 [µs]"]
    rows = []
    for rep in reports:
        if "error" in rep:
            rows.append([f"`{rep['controller']}`", Cell(rep["error"], "bad")] + [""] * (len(header) - 2))
            continue
        b = rep["builds"]
        f2, fs, d2 = b.get("float-O2"), b.get("float-Os"), b.get("double-O2")
        ips = f2["instructions_per_step"]
        over = ips["max"] > TARGET_INSTRUCTIONS
        worst = _worst_loop(rep)
        rows.append([
            f"`{rep['controller']}`",
            Cell(f"{num(ips['median'], '.0f')} ({ips['max']})", "bad" if over else "ok"),
            num(fs['instructions_per_step']['median'], '.0f') if fs else "n/a",
            num(d2['instructions_per_step']['median'], '.0f') if d2 else "n/a",
            num(f2['us_at_168mhz_estimate'], '.1f'),
            f"{f2['flash_bytes']} / {fs['flash_bytes'] if fs else 'n/a'}",
            f"{f2['ram_bytes']}", f"{f2['stack_bytes']} (≤ {num(f2['stack_bound_bytes'])} + lib)",
            Cell(", ".join(f2["double_calls"]) or "none", "bad" if f2["double_calls"] else "ok"),
            num(f2["max_rel_error"], ".2g"), num(f2["max_rel_error_float_inputs"], ".2g"),
            "n/a" if worst is None else Cell(num(worst, ".1e"), "ok" if worst <= 0.01 else "bad"),
            num(rep.get("host_ns_per_step"), ".0f"), num(paper_us, ".2f"),
        ])
    return Table(header, rows, right=tuple(range(1, len(header))))


def targets(reports: list[dict]) -> list[tuple]:
    """The targets of docs/export-c.md as (target, met, what was measured)."""
    failed = [r["controller"] for r in reports if "error" in r]
    reports = [r for r in reports if "error" not in r]
    by = {r["controller"]: r for r in reports}
    out = []
    warn = failed + [r["controller"] for r in reports if any(b["warnings"] for b in r["builds"].values())]
    dbl = [r["controller"] for r in reports
           if any(b["double_calls"] for k, b in r["builds"].items() if k.startswith("float"))]
    out.append(("every law builds with no warning and no double call in the float image", not warn and not dbl,
                f"{len(reports) + len(failed)} law(s); failed or warned: {', '.join(warn) or 'none'}; double calls: {', '.join(dbl) or 'none'}"))
    f = by.get("fxt-ibs")
    if f:
        b = f["builds"]["float-O2"]
        out.append((f"fxt-ibs float -O2 <= {TARGET_FXT_IBS_INSTRUCTIONS} instructions/step and <= "
                    f"{TARGET_FXT_IBS_FLASH} B flash",
                    b["instructions_per_step"]["max"] <= TARGET_FXT_IBS_INSTRUCTIONS
                    and b["flash_bytes"] <= TARGET_FXT_IBS_FLASH,
                    f"{num(b['instructions_per_step']['median'], '.0f')} median, {b['instructions_per_step']['max']} max; "
                    f"{b['flash_bytes']} B"))
    over = {r["controller"]: r["builds"]["float-O2"] for r in reports
            if r["builds"]["float-O2"]["instructions_per_step"]["max"] > TARGET_INSTRUCTIONS}
    out.append((f"every law <= {TARGET_INSTRUCTIONS} instructions/step (float -O2)", not over,
                "; ".join(f"{k}: {b['instructions_per_step']['max']}, dominated by "
                          + ", ".join(f"{fn} {num(share, '.0%')}" for fn, share in list(b["top_functions"].items())[:3])
                          for k, b in over.items()) or "all within"))
    errs = {r["controller"]: r["builds"]["float-O2"] for r in reports}
    bad = {k: b for k, b in errs.items() if b["max_rel_error"] > TARGET_FLOAT_REL_ERROR}
    out.append((f"float outputs within {num(TARGET_FLOAT_REL_ERROR, 'g')} relative of the host double law on every step",
                not bad, "; ".join(f"{k}: {num(b['max_rel_error'], '.2g')} ({num(b['max_rel_error_float_inputs'], '.2g')} against the "
                                   "double law on the float-rounded inputs)" for k, b in bad.items())
                + ("; the rest is the rounding of the inputs (docs/export-c.md)" if bad else "all within")))
    loops = {r["controller"]: _worst_loop(r) for r in reports if "closed_loop" in r}
    if loops:
        bad_loop = {k: v for k, v in loops.items() if v is not None and v > 0.01}
        out.append(("float closed loop within 1 % of the double flight's tracking RMS", not bad_loop,
                    f"worst {num(max((v for v in loops.values() if v is not None), default=0), '.2g')} relative"
                    + (f"; over: {', '.join(bad_loop)}" if bad_loop else "")))
    return out


# --- the report's section -------------------------------------------------------------------------
def section_run(inputs) -> Outcome:
    """The paper's law (:data:`SECTION_CONTROLLER`) on the Cortex-M4F; ``skipped`` (a reason) without the tools."""
    from ..codegen.cortex_m4 import missing_tools
    from ..jsonsafe import json_safe

    why = missing_tools()
    if why:
        return Outcome({"skipped": why})
    # the closed loop: the 100-s spiral only, with the float C on the host and through the emulator
    return Outcome(json_safe(run_law(SECTION_CONTROLLER, loop=1, lockstep=True)))


def content(result: dict, results: dict) -> list:
    """The section's chapter: the table of one law and the targets, or why it was skipped."""
    if "skipped" in result:
        return [Markdown(f"Skipped: {result['skipped']}. `fxtquad export-c --controller {SECTION_CONTROLLER} "
                         "--target cortex-m4f --out DIR` measures it where the tools are installed.")]
    intro = (f"`{result['controller']}` (default gains, preset `{result['vehicle']}`) compiled by "
             f"{result['compiler']} (`{result['flags']}`, {result['libc']}) and run on {result['emulator']} over "
             f"{result['recorded_steps']} steps of its {result['recorded_from']} flight. Counts are "
             f"*instructions* ({result['counting']}); the µs column is an {result['cycle_basis']}. The paper's "
             "Table 3 figure is its desktop MATLAB time per step.")
    rows = [[t, Cell("met" if ok else "not met", "ok" if ok else "bad"), what] for t, ok, what in targets([result])]
    blocks = [Markdown(intro), table([result]), Table(["target", "verdict", "measured"], rows, css="claims")]
    emu = result.get("closed_loop_emulated")
    if emu:
        blocks.append(Markdown(f"The float build flying the {emu['flight']} ({num(emu['seconds'], '.0f')} s): position RMS "
                               f"{num(emu['position_rms_emulated'], '.9g')} m, against "
                               f"{num(emu['position_rms_host_float'], '.9g')} m for the same C on the host and "
                               f"{num(emu['position_rms_double'], '.9g')} m for the double kernel; the largest "
                               f"difference of a state from the host float flight, {num(emu['max_state_diff'], '.2g')}."))
    return blocks


#: The report's section (``experiments/registry.py`` lists it).
SECTION = Section(RESULTS_KEY, TITLE, "embedded", run=section_run, content=content)
