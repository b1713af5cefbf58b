"""Events a flight is too short to see: a warning for each, never a refusal.

A user who writes ``[faults] start = 50`` into a 2-s flight expected a fault; the flight flies
as written (nothing happens), and :func:`late_events` says so in one line per case, which
``simulate()`` keeps in ``SimulationResult.warnings`` (``metrics.json`` ``"warnings"``) and
``fxtquad run`` prints on stderr (``warning: ...``). Warnings, not refusals, because a campaign
or a stress test that sweeps a start time or a delay across the flight's length is legitimate:
refusing one late grid point would refuse the whole campaign. The cases (docs/scenarios.md,
"Events after the end"):

* a gust, a ``step`` force or torque, a rotor fault or a payload change that starts at or
  after the end of the flight: it never happens;
* an actuator (``[actuators] delay``, or the preset's) or sensor (``[sensors] delay``) delay
  at least as long as the flight: no command reaches the motors, or no measurement the
  controller, during the whole flight.
"""

from __future__ import annotations


def _s(v: float) -> str:
    return f"{v:.6g} s"


def late_events(sc, vehicle=None) -> list[str]:
    """One line per event of ``sc`` that the flight is too short to see (module docstring).

    Parameters
    ----------
    sc : Scenario
    vehicle : Vehicle, optional
        The plant's vehicle (its actuators' delay when ``[actuators] delay`` is not given).

    Returns
    -------
    list of str
        Empty when every event happens within the flight.
    """
    end = sc.n_steps * sc.scenario.dt  # the last step's time [s]
    out = []

    def late(what: str, start: float) -> None:
        if start >= end:
            out.append(f"{what} = {_s(start)} is at or after the end of the flight ({_s(end)}): it never happens")

    for i, g in enumerate(sc.wind.gusts):
        late(f"wind.gusts[{i}].start", g.start)
    for name in ("force", "torque"):
        spec = getattr(sc.disturbance, name)
        if spec is not None and spec.kind == "step":
            late(f"disturbance.{name}.start", spec.start)
    if sc.faults is not None:
        late("faults.start", sc.faults.start)
    if sc.payload is not None:
        late("payload.start", sc.payload.start)
    delay = sc.actuators.delay
    if delay is None and vehicle is not None:
        delay = getattr(getattr(vehicle, "actuators", None), "delay", None)
    if delay is not None and delay > 0 and delay >= end:
        out.append(f"actuators.delay = {_s(delay)} is at least the flight's length ({_s(end)}): no command "
                   "reaches the motors during the flight")
    sensed = getattr(sc.sensors, "delay", 0.0) if sc.sensors is not None else 0.0
    if sensed > 0 and sensed >= end:
        out.append(f"sensors.delay = {_s(sensed)} is at least the flight's length ({_s(end)}): the "
                   "controller reads no measurement of the flight")
    return out


__all__ = ["late_events"]
