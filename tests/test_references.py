"""References: eq. 79, set-points, waypoint splines; the derivative-chain contract; bad CSVs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fxtquad
from fxtquad.errors import InputError
from fxtquad.reference import (REF_SIZE, REFERENCES, figure_eight, hover, load_waypoints, setpoint, spiral, step_x,
                               waypoints_from_arrays)

WAYPOINT_CSV = """t,x,y,z,yaw
0,0,0,0,0
2,1,0.5,1,0.3
3.5,1.5,-1,2,0.1
6,0,0,1,-0.4
"""

# (value slot, derivative slot) pairs of the layout in fxtquad.reference.base
CHAIN = [(i, i + 3) for i in range(12)] + [(15, 16), (16, 17)]


def _waypoints(tmp_path, text=WAYPOINT_CSV, name="wp.csv"):
    p = tmp_path / name
    p.write_text(text)
    return load_waypoints(p)


@pytest.fixture
def references(tmp_path):
    return {
        "spiral": spiral(),
        "spiral-odd": spiral(radius=3.0, omega=0.9, phase=0.4, z0=1.0, climb_rate=-0.3, yaw=0.7),
        "step-x": step_x(2.0, yaw=0.5),
        "hover": hover((1.0, -2.0, 3.0), yaw=-0.2),
        "figure-eight": figure_eight(radius=1.5, period=7.0, z=2.0, yaw=0.3),
        "waypoints": _waypoints(tmp_path),
    }


def test_every_registered_kind_goes_through_the_contract(references):
    assert {r.kind for r in references.values()} == set(REFERENCES.names())


def _times(kind):
    if kind == "waypoints":  # inside the spline (the hold at the ends is not differentiable in jerk)
        return np.array([0.3, 1.0, 1.999, 2.0, 2.7, 3.5, 4.2, 5.6])
    return np.array([1e-3, 0.5, 3.0, 17.3, 60.0, 99.9])


@pytest.mark.parametrize("kind", ["spiral", "spiral-odd", "step-x", "hover", "figure-eight", "waypoints"])
def test_each_slot_is_the_derivative_of_the_one_before(references, kind):
    ref = references[kind]
    h = 1e-5
    for t in _times(kind):
        r = ref.evaluate(t)
        assert r.shape == (REF_SIZE,) and np.all(np.isfinite(r))
        fd = (ref.evaluate(t + h) - ref.evaluate(t - h)) / (2 * h)  # central, error O(h^2)
        for val, der in CHAIN:
            scale = 1.0 + abs(r[der])
            assert abs(fd[val] - r[der]) < 1e-5 * scale, (kind, t, val, der, fd[val], r[der])


@pytest.mark.parametrize("kind", ["spiral", "spiral-odd", "step-x", "hover", "figure-eight", "waypoints"])
def test_reference_is_finite_and_pure(references, kind):
    ref = references[kind]
    ts = np.r_[np.linspace(0, 200, 401), 1e4, 1e6]
    first = np.array([ref.evaluate(t) for t in ts])
    again = np.array([ref.evaluate(t) for t in ts])
    assert np.all(np.isfinite(first))
    assert np.array_equal(first, again)


def test_spiral_is_eq79():
    """x = 8 sin(0.2 t), y = 8 sin(0.2 t + pi/2), z = -8 + 0.2 t, psi = 0."""
    for ref in (spiral(), fxtquad.load_scenario("spiral").build_reference()):
        for t in (0.0, 1.0, 7.5, 31.4159, 50.0, 100.0):
            r = ref.evaluate(t)
            assert r[0] == pytest.approx(8 * math.sin(0.2 * t), abs=1e-13)
            assert r[1] == pytest.approx(8 * math.sin(0.2 * t + math.pi / 2), abs=1e-13)
            assert r[2] == pytest.approx(-8 + 0.2 * t, abs=1e-13)
            assert r[15] == 0.0
            # analytic derivatives of eq. 79
            assert r[3] == pytest.approx(1.6 * math.cos(0.2 * t), abs=1e-13)
            assert r[5] == pytest.approx(0.2, abs=1e-15)
            assert r[6] == pytest.approx(-0.32 * math.sin(0.2 * t), abs=1e-13)
            assert r[13] == pytest.approx(8 * 0.2**4 * math.sin(0.2 * t + math.pi / 2), abs=1e-13)


def test_setpoints_hold_position_and_yaw():
    r = step_x(1.5, yaw=0.25).evaluate(3.0)
    np.testing.assert_array_equal(r[0:3], [1.5, 0.0, 0.0])
    assert r[15] == 0.25 and np.all(r[3:15] == 0) and r[16] == r[17] == 0
    r = setpoint((1, 2, 3), 0.5).evaluate(9.0)
    np.testing.assert_array_equal(r[0:3], [1, 2, 3])
    assert hover().kind == "hover" and step_x().kind == "step-x"


# --- waypoints -------------------------------------------------------------------------------
def test_waypoints_pass_through_points_and_rest_at_the_ends(tmp_path):
    ref = _waypoints(tmp_path)
    pts = np.loadtxt(tmp_path / "wp.csv", delimiter=",", skiprows=1)
    for row in pts:
        r = ref.evaluate(row[0])
        np.testing.assert_allclose(r[0:3], row[1:4], atol=1e-12)
        assert r[15] == pytest.approx(row[4], abs=1e-12)
    t0, t1 = pts[0, 0], pts[-1, 0]
    for t in (t0 + 1e-9, t1 - 1e-9):  # from inside the spline: at rest
        r = ref.evaluate(t)
        np.testing.assert_allclose(r[3:9], 0.0, atol=1e-7)
        assert abs(r[16]) < 1e-7 and abs(r[17]) < 1e-7
    # the vehicle is really moving in between
    assert np.linalg.norm(ref.evaluate(2.7)[3:6]) > 0.1
    # outside the time span: hold the end points, no motion
    for t, row in ((0.0, pts[0]), (t1, pts[-1]), (t1 + 5.0, pts[-1]), (1e5, pts[-1])):
        r = ref.evaluate(t)
        np.testing.assert_allclose(r[0:3], row[1:4], atol=1e-12)
        assert np.all(r[3:15] == 0) and r[16] == r[17] == 0


def test_waypoints_hold_the_first_point_before_a_late_start(tmp_path):
    ref = _waypoints(tmp_path, "t,x,y,z,yaw\n1,1,2,3,0\n2,2,2,3,0\n")
    np.testing.assert_allclose(ref.evaluate(0.0)[0:3], [1, 2, 3], atol=1e-14)
    np.testing.assert_allclose(ref.evaluate(0.5)[0:3], [1, 2, 3], atol=1e-14)
    # two points: the quintic with rest at both ends is the minimum-jerk profile 10s^3 - 15s^4 + 6s^5
    s = 0.3
    assert ref.evaluate(1.3)[0] == pytest.approx(1 + 10 * s**3 - 15 * s**4 + 6 * s**5, abs=1e-12)


def test_waypoints_yaw_in_degrees(tmp_path):
    deg = _waypoints(tmp_path, "t,x,y,z,yaw_deg\n0,0,0,0,0\n1,0,0,0,90\n2,0,0,0,45\n", name="d.csv")
    rad = _waypoints(tmp_path, f"t,x,y,z,yaw\n0,0,0,0,0\n1,0,0,0,{math.pi / 2!r}\n2,0,0,0,{math.pi / 4!r}\n",
                     name="r.csv")
    for t in (0.0, 0.5, 1.0, 1.7, 2.0):
        np.testing.assert_allclose(deg.evaluate(t), rad.evaluate(t), atol=1e-12)
    assert deg.evaluate(1.0)[15] == pytest.approx(math.pi / 2, abs=1e-12)


def test_waypoints_from_arrays_matches_csv(tmp_path):
    pts = np.loadtxt(__import__("io").StringIO(WAYPOINT_CSV), delimiter=",", skiprows=1)
    a = waypoints_from_arrays(pts[:, 0], pts[:, 1:4], pts[:, 4])
    b = _waypoints(tmp_path)
    assert np.array_equal(a.params, b.params)


BAD_CSVS = {
    "empty": ("", "empty file"),
    "blank": ("\n  \n", "empty file"),
    "header": ("time,x,y,z,yaw\n0,0,0,0,0\n1,1,1,1,0\n", "header"),
    "short-header": ("t,x,y,z\n0,0,0,0\n1,1,1,1\n", "header"),
    "one-row": ("t,x,y,z,yaw\n0,0,0,0,0\n", "at least two"),
    "no-rows": ("t,x,y,z,yaw\n", "at least two"),
    "columns": ("t,x,y,z,yaw\n0,0,0,0,0\n1,1,1,1\n", "line 3"),
    "text": ("t,x,y,z,yaw\n0,0,0,0,0\n1,one,1,1,0\n", "line 3: non-numeric"),
    "nan": ("t,x,y,z,yaw\n0,0,0,0,0\n1,nan,1,1,0\n", "line 3: values must be finite"),
    "inf": ("t,x,y,z,yaw\n0,0,0,0,0\n1,1,inf,1,0\n", "finite"),
    "not-increasing": ("t,x,y,z,yaw\n0,0,0,0,0\n1,1,1,1,0\n1,2,2,2,0\n", "strictly increasing"),
    "decreasing": ("t,x,y,z,yaw\n0,0,0,0,0\n2,1,1,1,0\n1,2,2,2,0\n", "strictly increasing"),
    "negative-start": ("t,x,y,z,yaw\n-1,0,0,0,0\n1,1,1,1,0\n", ">= 0"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSVS))
def test_bad_waypoint_csv_raises_input_error(tmp_path, case):
    text, fragment = BAD_CSVS[case]
    with pytest.raises(InputError) as info:
        _waypoints(tmp_path, text)
    msg = str(info.value)
    assert msg.startswith("reference.file") and fragment in msg and "\n" not in msg


def test_unreadable_waypoint_files_raise_input_error(tmp_path):
    for path in (tmp_path / "missing.csv", tmp_path):  # missing; a directory
        with pytest.raises(InputError, match=r"^reference\.file .*cannot read"):
            load_waypoints(path)
    bad = tmp_path / "bytes.csv"
    bad.write_bytes(b"t,x,y,z,yaw\n0,0,0,0,0\n1,\xff,0,0,0\n")  # not UTF-8
    with pytest.raises(InputError, match=r"^reference\.file .*cannot read"):
        load_waypoints(bad)


def test_waypoint_csv_with_byte_order_mark_is_read(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf" + WAYPOINT_CSV.encode())  # as spreadsheet programs save it
    assert np.array_equal(load_waypoints(p).params, _waypoints(tmp_path).params)


def test_figure_eight_is_a_closed_lemniscate_of_gerono():
    rad, period = 1.5, 7.0
    ref = figure_eight(radius=rad, period=period, z=2.0, yaw=0.3)
    for t in np.linspace(0.0, 2 * period, 41):
        r = ref.evaluate(t)
        x, y = r[0], r[1]
        assert abs(rad**2 * y**2 - x**2 * (rad**2 - x**2)) < 1e-12  # R^2 y^2 = x^2 (R^2 - x^2)
        assert abs(r[2] - 2.0) == 0.0 and r[15] == 0.3 and r[5] == 0.0
        assert np.allclose(ref.evaluate(t + period)[:15], r[:15], atol=1e-12)  # one eight per period
    w = 2 * math.pi / period
    assert np.allclose(ref.evaluate(0.0)[3:5], [rad * w, rad * w], rtol=0, atol=1e-15)  # through the origin


def test_figure_eight_is_a_scenario_reference_kind():
    from fxtquad.scenario.config import parse_scenario

    sc = parse_scenario({"reference": {"kind": "figure-eight", "radius": 2.0, "period": 8.0, "z": 1.0}})
    assert sc.build_reference().kind == "figure-eight"
    with pytest.raises(InputError, match="period"):
        parse_scenario({"reference": {"kind": "figure-eight", "period": 0.0}})
