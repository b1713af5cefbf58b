"""Per-call CPU time of controller kernels alone, interleaved in one process (medians).

Run: ``python benchmarks/kernel_cost.py fxt-ibs fxt-ibs-do fxt-ibs-fxo`` (default: every
registered compiled controller). Each kernel is called from a compiled loop on 1000 states
recorded from its own 100-s spiral (``fxtquad.experiments.timing``), 40 passes per sample,
25 samples per kernel taken in turn, timed with ``time.process_time``: CPU time of this
process, which other jobs on a shared machine disturb much less than wall time does.

To compare two source trees, run it under each tree's ``PYTHONPATH`` in turn, several
times, and compare the medians of the rounds::

    for i in 1 2 3 4; do PYTHONPATH=old/src python benchmarks/kernel_cost.py fxt-ibs; \\
                          PYTHONPATH=new/src python benchmarks/kernel_cost.py fxt-ibs; done

Prints one JSON object, name -> median ns per call.
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import fxtquad
from fxtquad.control import REGISTRY, make_controller
from fxtquad.experiments.timing import _call_many, _samples


def main(names, samples: int = 25, passes: int = 40, n_states: int = 1000) -> dict:
    data = {}
    for name in names:
        ctrl = make_controller(name)
        run = fxtquad.simulate("spiral", ctrl)
        x, xc, r, t = _samples(run, n_states)
        g = ctrl.params(run.vehicle)
        _call_many(ctrl.kernel, x, xc, r, t, g, 2)  # compile and warm
        data[name] = (ctrl.kernel, x, xc, r, t, g)
    times = {n: [] for n in names}
    for _ in range(samples):
        for name in names:
            k, x, xc, r, t, g = data[name]
            t0 = time.process_time()
            _call_many(k, x, xc, r, t, g, passes)
            times[name].append((time.process_time() - t0) / (passes * len(t)) * 1e9)
    return {n: statistics.median(v) for n, v in times.items()}


if __name__ == "__main__":
    chosen = sys.argv[1:] or [n for n in REGISTRY if getattr(REGISTRY[n], "compiled", False)]
    print(json.dumps(main(chosen)))
