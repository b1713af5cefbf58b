"""What a controller written in Python costs per control step beyond the law itself.

Run from the repository root::

    python benchmarks/bench_python_controller.py [--repeat N] [--duration S]

The law is the Python PD of docs/controllers.md ("Writing your own"), flown on the shipped
spiral (dt = 1 ms, one control step per step, every step logged). For each repeat, in the
same process and interleaved:

* ``flight``: the wall time of ``fxtquad.simulate(spiral, law)`` (the compiled loop calls
  the law back at each control step, :mod:`fxtquad.simulation.pycall`), N = its steps;
* ``law alone``: N calls ``law(t, x, xc, r, vehicle)`` in a Python loop, on a state and
  reference of that flight;
* ``overhead = (flight - law alone) / N``: everything the flight adds to the law (the callback,
  the copies in and out, the compiled plant/RK4/reference/logging and the set-up), the target
  being <= 3 us.

Times are the process's CPU time (``time.process_time``), not wall time: on a machine shared
with other jobs the wall time of a flight includes theirs.

For comparison (same repeats): the uncompiled engine (``simulate(..., python=True)``, what a
Python controller flew before) and the segment-by-segment alternative (``Stepper`` +
``ExternalCommand``: one compiled call per control step), both per step on a shorter flight,
and the compiled ``pid`` flight per step. Medians of the repeats are printed.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

def _docs_law():
    """The Python controller of docs/controllers.md (``MyPD``), executed from the document itself."""
    import re

    src = (Path(__file__).resolve().parents[1] / "docs" / "controllers.md").read_text()
    code = re.search(r"```python\n(# my_law.py\n.*?)```", src, re.S).group(1)
    ns: dict = {"__name__": "my_law"}
    exec(compile(code, "controllers.md", "exec"), ns)
    return ns["MyPD"]()


def _stepper_flight(sc, law):
    """Fly ``sc`` with ``law`` through Stepper + ExternalCommand: one compiled call per control step."""
    from fxtquad.control.external import ExternalCommand
    from fxtquad.simulation.flight import wire
    from fxtquad.simulation.stepper import Stepper

    ext = ExternalCommand(state_names=law.state_names)
    f = wire(sc, ext)
    st = Stepper(f, sc.n_steps, sc.output.log_every)
    st.advance(0)
    cmd = st.command
    veh = f.model
    nc = law.state_size
    while not st.done:
        u, dxc, aux = law.compute(st.t, st.measurement, st.xc, st.reference, veh)
        cmd[0:4] = u
        cmd[4:4 + nc] = dxc
        cmd[4 + nc:] = aux
        st.advance(st.k + st.every if st.k + st.every <= sc.n_steps else None)
    return st


#: CPU time of this process: on a machine shared with other jobs, wall time charges their share to us.
_clock = time.process_time


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--duration", type=float, default=100.0, help="Spiral length of the main measurement [s].")
    p.add_argument("--short", type=float, default=2.0, help="Flight length of the slow comparisons [s].")
    p.add_argument("--wall", action="store_true", help="Wall time instead of this process's CPU time.")
    args = p.parse_args(argv)
    global _clock
    if args.wall:
        _clock = time.perf_counter

    import fxtquad

    law = _docs_law()
    sc = fxtquad.load_scenario("spiral").with_changes(scenario={"duration": args.duration})
    short = fxtquad.load_scenario("spiral").with_changes(scenario={"duration": args.short})
    ref = fxtquad.simulate(sc, law)  # warm: compiles (or loads) the loop and the callback kernel
    assert ref.status == fxtquad.Status.COMPLETED, ref.message
    fxtquad.simulate(short, law, python=True)
    _stepper_flight(short, law)
    fxtquad.simulate(sc, "pid")
    n = sc.n_steps + 1  # control steps: one per step, and the last step's
    k = len(ref.t) // 2
    x, r, xc, veh = ref.states[k].copy(), ref.references[k].copy(), np.zeros(law.state_size), ref.vehicle
    t_mid = float(ref.t[k])
    call = law.law

    rows = {"flight": [], "law": [], "overhead": [], "uncompiled": [], "stepper": [], "pid": []}
    for _ in range(args.repeat):
        t0 = _clock()
        res = fxtquad.simulate(sc, law)
        t1 = _clock()
        for _i in range(n):
            call(t_mid, x, xc, r, veh)
        t2 = _clock()
        rows["flight"].append((t1 - t0) / n)
        rows["law"].append((t2 - t1) / n)
        rows["overhead"].append(((t1 - t0) - (t2 - t1)) / n)
        ns = short.n_steps + 1
        t0 = _clock()
        fxtquad.simulate(short, law, python=True)
        t1 = _clock()
        _stepper_flight(short, law)
        t2 = _clock()
        for _i in range(ns):
            call(t_mid, x, xc, r, veh)
        t3 = _clock()
        rows["uncompiled"].append(((t1 - t0) - (t3 - t2)) / ns)
        rows["stepper"].append(((t2 - t1) - (t3 - t2)) / ns)
        t0 = _clock()
        fxtquad.simulate(sc, "pid")
        rows["pid"].append((_clock() - t0) / n)
        assert res.status == fxtquad.Status.COMPLETED
    med = {k: statistics.median(v) * 1e6 for k, v in rows.items()}
    print(f"Python PD of docs/controllers.md on the {args.duration:g}-s spiral, {n} control steps, "
          f"median of {args.repeat} [us per control step, {'wall' if args.wall else 'CPU'} time]")
    print(f"  flight, compiled loop calling the law back    {med['flight']:8.2f}")
    print(f"  the law alone (N calls in a Python loop)      {med['law']:8.2f}")
    print(f"  overhead = (flight - law alone) / N           {med['overhead']:8.2f}   (target <= 3)")
    print(f"  overhead, uncompiled engine (python=True)     {med['uncompiled']:8.2f}   ({args.short:g}-s spiral)")
    print(f"  overhead, Stepper + ExternalCommand           {med['stepper']:8.2f}   ({args.short:g}-s spiral)")
    print(f"  compiled pid flight, whole step               {med['pid']:8.2f}")
    print(f"  flight / law alone                            {med['flight'] / med['law']:8.3f}x")


if __name__ == "__main__":
    main()
