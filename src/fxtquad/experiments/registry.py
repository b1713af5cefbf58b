"""The sections of ``fxtquad reproduce``, in report order: one :class:`~.base.Section` each.

``fxtquad reproduce`` runs them (each after the sections it needs, :func:`~.base.run_order`),
draws their figures, and renders report.md and report.html from the same chapters in this
order. A new section is one more ``Section(...)`` here (see DEVELOPERS.md, "Report sections").
"""

from __future__ import annotations

from . import baselines, beyond, embedded, real_flights, report, rigid_body, saturation, tuning
from .base import Section

SECTIONS: tuple[Section, ...] = (
    Section("table2", "Table 2: the spiral of eq. 79 (100 s)", "table2",
            run=report.run_table2, content=report.table2_content, figures=report.table2_figures),
    Section("fig13", "Fig. 13: 1 m step in x, with and without integral terms", "fig13",
            run=report.run_fig13, content=report.fig13_content, figures=report.fig13_figures),
    Section("table3", "Table 3: per-step controller compute time", "table3", needs=("table2",), flights_of=("table2",),
            run=report.run_table3, content=report.table3_content, figures=report.table3_figures),
    Section("fixed_time", "Fixed-time check: settling time against initial error", "fixed-time",
            run=report.run_fixed_time, content=report.fixed_time_content, figures=report.fixed_time_figures),
    Section("fixed_time_attitude", "Fixed-time check that can fail: settling-time growth per decade of error",
            "fixed-time-attitude", run=report.run_fixed_time_attitude, content=report.fixed_time_attitude_content,
            figures=report.fixed_time_attitude_figures),
    Section("paper_sensitivity", "The paper's law against the alpha' filter", "sensitivity",
            run=report.run_paper_sensitivity, content=report.sensitivity_content),
    Section("claims", "Claims audit", "claims", needs=report.CLAIMS_NEED,
            run=report.run_claims, content=report.claims_content),
    Section("beyond_the_paper", "Beyond the paper: realistic motors, wind, sensors, model error, disturbance",
            "beyond", needs=("table2",), run=beyond.run_section, content=beyond.content, figures=beyond.figures),
    Section("observer", "Beyond the paper: with a disturbance observer", "observer", needs=("beyond_the_paper",),
            flights_of=("beyond_the_paper",), stored_at=("beyond_the_paper", "observer"),
            run=beyond.run_observer, content=beyond.observer_content, figures=beyond.observer_figures),
    Section(rigid_body.RESULTS_KEY, rigid_body.TITLE, "rigid-body", needs=("table2", "fixed_time"),
            run=rigid_body.run_section, content=rigid_body.content),
    Section("beyond_the_paper_motors", "Beyond the paper: real motors", "beyond-motors", needs=("table2",),
            run=saturation.run_section, content=saturation.content),
    Section(baselines.RESULTS_KEY, "Beyond the paper: the strongest baselines on real motors", "beyond-baselines",
            run=baselines.run_section, content=baselines.content),
    Section(tuning.RESULTS_KEY, tuning.TITLE, "equal-budget-tuning", needs=tuning.NEEDS,
            run=tuning.run_section, content=tuning.content),
    Section(real_flights.RESULTS_KEY, real_flights.TITLE, "real-flights",
            run=real_flights.run_section, content=real_flights.content),
    # the Cortex-M4F build of the paper's law (skipped, with the reason, without the ARM tools)
    embedded.SECTION,
)
