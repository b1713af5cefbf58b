"""Where eq. 6 and the rigid body part, in numbers: the tables of docs/rigid-body.md.

Run from the repository root::

    python benchmarks/rigid_body_gaps.py [--skip-mujoco]

Prints (none of these is a timing: the numbers do not depend on the machine):

1. the right-hand-side gap at amplitude ``a`` (``fxtquad.plant.compare.rhs_gap``, preset
   ``paper``) for a = 1e-4 ... 1e-1 and its log-log slope;
2. the open-loop tilt manoeuvre replayed through both plants
   (``fxtquad.plant.compare.tilt_divergence``, preset ``paper-physical``), with the banked
   turn's yaw rate of 0.5 rad/s and without yaw motion;
3. the closed-loop hover from an attitude and rate offset of size ``a``: the largest gap
   between the ZYX angles flown on the two plants over 3 s (as
   ``tests/test_rigid_body_flight.py`` flies it), for se3, pid and fxt-ibs;
4. ``pid`` hovering with every robustness block on (``tests/test_blocks.py:ALL_ON``) on
   both plants: the largest position and attitude gap and the largest roll or pitch;
5. the MuJoCo cross-check (the flights and the MJCF model of ``tests/test_rigid_body.py``):
   largest position and attitude gap over 10 s, with the flights' peak tilt and body rate.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

import fxtquad
from fxtquad.plant import PRESETS
from fxtquad.plant.compare import rhs_gap, tilt_divergence
from fxtquad.scenario import load_scenario

TESTS = Path(__file__).resolve().parents[1] / "tests"


def _hover(plant, a=None, **changes):
    changes["scenario"] = {"duration": 3.0 if a is not None else 2.0} | changes.get("scenario", {})
    if a is not None:
        changes["initial"] = {"position": [0.0, 0.0, 0.0], "attitude": [a, -0.7 * a, 0.5 * a],
                              "rates": [0.8 * a, 0.6 * a, -0.9 * a]}
    return load_scenario("hover").with_changes(plant={"model": plant}, **changes)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-mujoco", action="store_true")
    args = ap.parse_args(argv)

    amps = np.logspace(-4, -1, 7)  # as tests/test_rigid_body.py
    gaps = [rhs_gap(PRESETS["paper"], a) for a in amps]
    slope = np.polyfit(np.log(amps), np.log(gaps), 1)[0]
    print(f"1. rhs gap: a = 1e-4: {gaps[0]:.2g}, a = 0.1: {gaps[-1]:.2g}; log-log slope over 7 amplitudes {slope:.4f}")

    print("2. tilt manoeuvre after 1 s (paper-physical): tilt, banked turn attitude / position gap, "
          "no yaw motion attitude / position gap")
    turn = tilt_divergence(PRESETS["paper-physical"])
    still = tilt_divergence(PRESETS["paper-physical"], yaw_rate=0.0)
    for a, b in zip(turn, still):
        print(f"   {a['tilt_deg']:3.0f} deg: {a['attitude_gap_rad']:.3f} rad ({math.degrees(a['attitude_gap_rad']):.1f} "
              f"deg), {a['position_gap_m']:.3g} m; {b['attitude_gap_rad']:.2g} rad "
              f"({math.degrees(b['attitude_gap_rad']):.2f} deg), {b['position_gap_m']:.2g} m")

    print("3. closed-loop hover, largest ZYX-angle gap over 3 s [rad]:")
    amps = [0.01, 0.02, 0.04, 0.08, 0.16, 0.32]
    for law in ("se3", "pid", "fxt-ibs"):
        row = [np.max(np.abs(fxtquad.simulate(_hover("paper-eq6", a), law).attitude
                             - fxtquad.simulate(_hover("rigid-body", a), law).attitude)) for a in amps]
        print(f"   {law:8} " + "  ".join(f"{g:.2g}" for g in row))

    sys.path.insert(0, str(TESTS))
    from test_blocks import ALL_ON  # noqa: E402  (the every-block-on scenario the tests fly)

    a, b = (fxtquad.simulate(_hover(p, **ALL_ON), "pid") for p in ("paper-eq6", "rigid-body"))
    print(f"4. every block on, pid hovering: position gap {np.max(np.abs(a.position - b.position)):.2g} m, "
          f"attitude gap {np.max(np.abs(a.attitude - b.attitude)):.2g} rad, largest roll or pitch "
          f"{math.degrees(np.max(np.abs(a.attitude[:, :2]))):.1f} deg")

    if args.skip_mujoco:
        return
    import test_rigid_body as T  # noqa: E402  (its MJCF model and replays: the same check as the test)
    from fxtquad.plant import rigid_body as rb

    print("5. MuJoCo cross-check, 10 s: peak tilt, peak |w|, position gap, attitude gap")
    for name, flight in (("se3 spiral", T._spiral_flight), ("se3 roll to 60 deg", T._roll_flight)):
        v, (U, _), x0 = flight()
        ours, theirs = T.replay_ours(v, U, x0, T.DT), T.replay_mujoco(v, U, x0, T.DT)
        pos = np.max(np.linalg.norm(ours[:, 0:3] - theirs[:, 0:3], axis=1))
        att = max(rb.attitude_difference(p[rb.QW:rb.QZ + 1], q[rb.QW:rb.QZ + 1]) for p, q in zip(ours, theirs))
        w = np.max(np.linalg.norm(ours[:, rb.P:rb.R + 1], axis=1))
        print(f"   {name:20} {T._tilt_deg(ours[::10]).max():.1f} deg  {w:.1f} rad/s  {pos:.2g} m  {att:.2g} rad")


if __name__ == "__main__":
    main()
