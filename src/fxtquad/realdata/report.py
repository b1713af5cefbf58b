"""``fxtquad validate`` and ``fxtquad identify`` outputs: validation.json, report.md, report.html, figures.

Written whole or not at all through :func:`fxtquad.outputs.staged_output` (with the manifest).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..jsonsafe import json_safe
from ..reporting.document import Chapter, Document, Figure, Markdown, write_report
from ..reporting.format import Table, num


def _figure(row, out: Path) -> Figure | None:
    """Real and simulated position (time and plane), their errors and the motor commands of one flight."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    real = row.series.get("real")
    if real is None:
        return None
    stem = row.file.replace("/", "__").split(".")[0]
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5))
    t = real["t"]
    for k, lab in enumerate("xyz"):
        ax[0, 0].plot(t, real["position"][:, k], label=f"real {lab}")
        ax[0, 0].plot(t, real["setpoint"][:, k], "k:", lw=0.8)
    if "position" in row.series:
        ts, ps = row.series["t"], row.series["position"]
        for k, lab in enumerate("xyz"):
            ax[0, 0].plot(ts, ps[:, k], "--", label=f"sim {lab}")
        ax[0, 1].plot(ps[:, 0], ps[:, 1], "--", label="sim")
        es = np.linalg.norm(np.column_stack([np.interp(t, ts, ps[:, k]) for k in range(3)]) - real["setpoint"], axis=1)
        ax[1, 0].plot(t, es, label="sim |p - sp|")
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel("position [m]")
    ax[0, 0].legend(fontsize=6, ncol=2)
    ax[0, 1].plot(real["position"][:, 0], real["position"][:, 1], label="real")
    ax[0, 1].plot(real["setpoint"][:, 0], real["setpoint"][:, 1], "k:", label="setpoint")
    ax[0, 1].set_aspect("equal")
    ax[0, 1].set_xlabel("x [m]")
    ax[0, 1].set_ylabel("y [m]")
    ax[0, 1].legend(fontsize=7)
    ax[1, 0].plot(t, np.linalg.norm(real["position"] - real["setpoint"], axis=1), label="real |p - sp|")
    ax[1, 0].set_xlabel("t [s]")
    ax[1, 0].set_ylabel("tracking error [m]")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(t, real["pwm"], lw=0.6)
    ax[1, 1].set_xlabel("t [s]")
    ax[1, 1].set_ylabel("logged PWM M1..M4 [counts]")
    fig.suptitle(f"{row.file} ({row.controller})", fontsize=9)
    fig.tight_layout()
    png = out / "figures" / f"{stem}.png"
    png.parent.mkdir(exist_ok=True)
    fig.savefig(png, dpi=80)
    plt.close(fig)
    return Figure(stem, f"{row.file}: real (solid) and simulated (dashed) position, setpoint dotted; "
                        "tracking errors; logged motor PWM.", png=png)


def summary_blocks(summary: dict) -> list:
    """The summary table of the targets (met / not met with the numbers)."""
    rows = []
    cl = summary.get("closed_loop")
    if cl:
        if cl["simulation_lost"]:
            rows.append(["closed loop: simulations lost (diverged), counted as infinite", str(len(cl["simulation_lost"])),
                         "0", "not met"])
            rows.append(["closed loop: median |sim/real - 1| over completed flights",
                         num(cl["median_abs_ratio_minus_1_completed"]), "(diagnostic)", ""])
        rows.append(["closed loop: median |sim/real - 1| of position RMS", num(cl["median_abs_ratio_minus_1"]),
                     "<= 0.20", "met" if cl["met_median"] else "not met"])
        rows.append(["closed loop: worst factor sim/real", num(cl["worst_factor"]), "<= 1.6",
                     "met" if cl["met_every_flight"] else "not met"])
    ol = summary.get("open_loop")
    if ol:
        rows.append(["open loop: median RMSE / constant-thrust baseline", num(ol["median_ratio"]), "<= 0.7",
                     "met" if ol["met_median"] else "not met"])
        rows.append(["open loop: worst trefoil flight", num(ol["worst_trefoil_ratio"]), "<= 0.7",
                     "met" if ol["met_every_trefoil"] else "not met"])
        rows.append(["open loop, thrust trimmed before the window: median", num(ol["median_ratio_trimmed"]),
                     "(diagnostic)", ""])
        rows.append(["open loop, trimmed: worst trefoil flight", num(ol["worst_trefoil_ratio_trimmed"]),
                     "(diagnostic)", ""])
        rows.append(["open loop, each flight's mean offset removed: median", num(ol["median_ratio_unbiased"]),
                     "(diagnostic)", ""])
        rows.append(["open loop, mean offset removed: worst trefoil flight", num(ol.get("worst_trefoil_ratio_unbiased")),
                     "(diagnostic)", ""])
        rows.append(["motion capture against the accelerometer, means removed (no model): median / worst trefoil",
                     f"{num(ol.get('median_ratio_kinematic'))} / {num(ol.get('worst_trefoil_ratio_kinematic'))}",
                     "(the measurement's floor)", ""])
        rows.append(["open loop: slow flights, median", num(ol["slow_flights_median_ratio"]), "(not expected)", ""])
    rk = summary.get("ranking")
    if rk:
        rows.append(["sign of (Mellinger - PID) real RMS reproduced", f"{rk['speeds_reproduced']} of 3 speeds",
                     ">= 2", "met" if rk["met"] else "not met"])
    return [Table(["target (test flights only)", "measured", "target", "verdict"], rows, right=(1,))]


def flight_table(rows: list[dict]) -> Table:
    """One row per flight (validation.json entries): status, split, real and simulated RMS, open loop."""
    out = []
    for n in rows:
        out.append([n["file"], n["controller"], n["status"], "train" if n.get("used_for_identification") else "test",
                    num(n.get("real_position_rms")), num(n.get("sim_position_rms")),
                    num(n.get("specific_force_rmse")), num(n.get("baseline_specific_force_rmse")),
                    num(n.get("thrust_trim")), num(n.get("battery_median"))])
    return Table(["flight", "controller", "status", "split", "real RMS [m]", "sim RMS [m]", "SF RMSE [m/s²]",
                  "baseline [m/s²]", "thrust trim", "battery [V]"], out, right=(4, 5, 6, 7, 8, 9))


def causes_table(rows: list[dict]) -> Table:
    """One row per validated flight: the measured causes (``diagnostics``): thrust offset split into
    accelerometer and thrust, battery, motors at the cap, lowest height, integrals, motor spread, ablations."""
    out = []
    for n in rows:
        d = n.get("diagnostics")
        if not d:
            continue
        to = d["thrust_offset"]
        ab = d.get("ablations", {})

        def abl(k):
            a = ab.get(k)
            if a is None:
                return ""
            return num(a["sim_position_rms"]) if a["sim_position_rms"] is not None else a["status"]

        init = d.get("initial_integrals", {})
        out.append([n["file"], num(to["accelerometer_over_kinematics"]), num(to["kinematics_over_model"]),
                    f"{to['battery']['median']:.2f} ({to['battery']['min']:.2f}-{to['battery']['max']:.2f})",
                    num(to["pwm_at_cap_share"]), num(to["height_min"]),
                    num(init.get("vz_integral", init.get("int_ez_offset"))),
                    num(d["real_motor_spread"]), num(d.get("sim_motor_spread")),
                    num(n.get("sim_position_rms")), abl("battery_median"), abl("integrals_at_hover"),
                    abl("equal_motors"), abl("open_loop_delay")])
    return Table(["flight", "accel / mocap", "mocap / model", "battery [V]", "PWM at cap", "lowest z [m]",
                  "vz or z integral", "real motor spread [N]", "sim motor spread [N]", "sim RMS [m]",
                  "battery at median", "integrals at hover", "equal motors", "open-loop delay"], out,
                 right=tuple(range(1, 14)))


def write_validation(rows, summary: dict, out_dir: Path, *, version: str, vehicle: str, figures: bool = True) -> None:
    """validation.json, report.md, report.html and the figures into ``out_dir`` (a staged directory)."""
    data = {"fxtquad_version": version, "vehicle": vehicle, "flights": [r.row() for r in rows],
            "summary": summary}
    (out_dir / "validation.json").write_text(json.dumps(json_safe(data), indent=1) + "\n", encoding="utf-8")
    figs = {}
    if figures:
        for r in rows:
            if r.status != "excluded":
                f = _figure(r, out_dir)
                if f is not None:
                    figs[f.stem] = f
    intro = [Markdown(f"fxtquad {version}, vehicle `{vehicle}`: the simulator against {len(rows)} real flights "
                      "(docs/validation.md says what each number means). Targets on the flights not used for "
                      "identification.")]
    chapters = [Chapter("summary", "Summary", summary_blocks(summary)),
                Chapter("causes", "Measured causes", [
                    Markdown("Per flight: the accelerometer's mean body-z specific force over motion capture's "
                             "(its scale) and motion capture's over the model's (the thrust per mass the map "
                             "misses); the battery (median, range); the share of rows with a motor at 65535; "
                             "the lowest height; the integral the simulation started from (the PID's z-velocity "
                             "or the Mellinger's z-position integral, from the log); the motors' spread about "
                             "their mean, real and simulated; and, with `--ablations`, the simulated RMS with "
                             "one cause changed at a time (the battery at its median, the integrals at their "
                             "hover values, four equal motors, the open loop's 40 ms delay)."),
                    causes_table(data["flights"])]),
                Chapter("flights", "Flights", [flight_table(data["flights"])], figures=list(figs))]
    excluded = [r for r in rows if r.status == "excluded"]
    if excluded:
        chapters[1].blocks.append(Markdown("Excluded: " + "; ".join(f"`{r.file}`: {r.reason}" for r in excluded)))
    write_report(Document("Against real flights", intro, chapters, page_title="fxtquad validate"), out_dir, figs)
