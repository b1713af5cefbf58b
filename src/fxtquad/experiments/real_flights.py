"""Against real flights: the shipped NanoBench flights through ``fxtquad validate`` (docs/validation.md).

The section flies every shipped flight (open loop and closed loop, the firmware controllers in
the identified ``crazyflie-nb``) exactly as ``fxtquad validate --data <shipped>`` does, and
reports the targets on the flights the identification never saw.
"""

from __future__ import annotations

from ..reporting.claims import real_flight_claims, real_flight_numbers
from ..reporting.document import Heading, Markdown
from ..reporting.format import num
from .base import Outcome
from .report import claims_table

#: Results key and report heading.
RESULTS_KEY = "against_real_flights"
TITLE = "Against real flights: a Crazyflie identified from real logs, the firmware's controllers"
INTRO = ("35 real Crazyflie 2.1 flights under motion capture (NanoBench, BSD-3; shipped in the package) "
         "against the simulator: the vehicle identified from 8 train flights (`fxtquad identify`, preset "
         "`crazyflie-nb`), the firmware's PID and Mellinger position controllers (`cf-pid`, `cf-mellinger`) "
         "flying the logged setpoints from the logged state. Open loop: the model's specific force from the "
         "logged PWM and battery against the accelerometer, beside the flight's mean (the constant-thrust "
         "baseline). Targets on the test flights only; docs/validation.md gives the definitions and the causes.")


def run_section(inputs) -> Outcome:
    """Validate the shipped flights (:func:`fxtquad.realdata.validate.validate`)."""
    from ..realdata import shipped_data
    from ..realdata.validate import validate

    import inspect

    vehicle = inspect.signature(validate).parameters["vehicle"].default  # validate's own default, named in the claims
    rows, refused, summary = validate(shipped_data(), vehicle=vehicle)
    return Outcome({"summary": summary, "flights": [r.row() for r in rows], "vehicle": vehicle})


def content(sec: dict, results: dict) -> list:
    """The chapter: the targets with their verdicts, then every flight."""
    from ..realdata.report import causes_table, flight_table, summary_blocks

    est = sec["summary"].get("estimator_model", {})
    claims = [c.as_dict() for c in real_flight_claims(real_flight_numbers(sec))]
    return [Markdown(INTRO), Heading("Targets (flights not used for identification)"), *summary_blocks(sec["summary"]),
            Heading("Claims on the real vehicle (computed from the targets' numbers)"), claims_table(claims),
            Markdown(f"Estimator model measured on the train flights: latency {num(est.get('delay', 0) * 1e3, '.0f')} ms "
                     f"(reported, not flown), position noise {num(est.get('position_noise', 0) * 1e3, '.1f')} mm.",
                     css="small"),
            Heading("Measured causes, per flight"), causes_table(sec["flights"]),
            Heading("Every flight"), flight_table(sec["flights"])]
