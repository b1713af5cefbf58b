"""The fixed-time disturbance observer (control/fxo.py) and fxt-ibs-fxo / fxt-ibs-sat-fxo.

Truth: the worst-case constant is recomputed from its definition; the time-change formula
of the settling time against an independent ODE integration of the error dynamics; the
implicit step against its own equation; the discrete observer fed with the exact rate of a
known signal; closed loop, the estimate against the force the environment logs (fd_*).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fxtquad
from fxtquad.control import make_controller
from fxtquad.control.fxo import (FC, FD, STEP_CONSTANT, WORST_CASE_CONSTANT, FxoGains, fxo_vector, implicit_step,
                                 injection_gains, scaled_rate, settling_bound, settling_time, worst_case_constant,
                                 worst_case_integral)
from fxtquad.errors import InputError
from fxtquad.experiments.observer import open_loop_errors, settled_after, settling_table
from fxtquad.plant.vehicle import PRESETS
from fxtquad.scenario import load_scenario

PAPER = PRESETS["paper"]
WEIGHT = PAPER.m * PAPER.g
GAINS = FxoGains()
T_POS = GAINS.fxo_time_pos


def test_worst_case_constant_is_the_maximum_of_its_integral():
    k, beta = worst_case_constant()
    assert k == pytest.approx(WORST_CASE_CONSTANT, rel=1e-9)
    for b in (0.1, 1.0, 5.0, 30.0, 300.0):
        assert worst_case_integral(b) <= k * (1 + 1e-12)
    from scipy import integrate, optimize

    # an error decaying along e^-s alone (b = 0) takes int_R g(e^-s) ds = int_0^inf g(Z) dZ / Z = pi
    pure = sum(integrate.quad(lambda s: scaled_rate(math.exp(-s)), a, b, limit=400, epsabs=1e-14)[0]
               for a, b in ((-150.0, 0.0), (0.0, 50.0)))
    assert pure == pytest.approx(math.pi, rel=1e-9) and pure < WORST_CASE_CONSTANT
    # from rest on the measurement: the step constant is the maximum over beta of int_0^inf g(beta t e^-t) dt

    step = lambda lb: -integrate.quad(lambda t: scaled_rate(10 ** lb * t * math.exp(-t)), 0, 60, limit=400)[0]  # noqa
    best = optimize.minimize_scalar(step, bounds=(0.0, 5.0), method="bounded", options={"xatol": 1e-9})
    assert -best.fun == pytest.approx(STEP_CONSTANT, rel=1e-7)


def test_the_bound_is_the_asked_time_and_the_supremum_over_initial_errors():
    for t, eps in ((0.3, 0.05), (0.1, 1.0), (2.0, 1e-3)):
        gn = FxoGains(fxo_time_pos=t, fxo_eps_vel=eps)
        assert settling_bound(gn) == pytest.approx(t, rel=1e-12)
        m1, m2 = injection_gains(t, eps)
        assert m1 / m2 == pytest.approx(eps)
    # the family e^-s (s - s0) with beta = 13.6 approaches the bound as s0 grows: it is a supremum
    _, beta = worst_case_constant()
    m1, m2 = injection_gains(GAINS.fxo_time_pos, GAINS.fxo_eps_vel)
    z0 = m1 * math.sqrt(GAINS.fxo_eps_vel)
    times = []
    for s0 in (2.0, 6.0, 12.0):
        b = beta * math.exp(s0) * z0
        a = -s0 * b  # zeta1(tau) = e^-tau (a + b tau)
        r = np.roots([m2, 0.0, m1, -abs(a)])
        r = float(max(v.real for v in r if abs(v.imag) < 1e-9))
        times.append(settling_time(-r * r, a + b))
    assert times[0] < times[1] < times[2] < T_POS and times[2] > 0.97 * T_POS


@pytest.mark.parametrize("e1, e2", [(0.0, 1.0), (0.0, 100.0), (0.3, -5.0), (-2.0, 50.0), (1e-3, 1e-2)])
def test_settling_time_formula_against_an_independent_ode_integration(e1, e2):
    """The time change is exact: integrate e1' = e2 - k1 phi1, e2' = -k2 phi1' phi1 in real time."""
    from scipy.integrate import solve_ivp

    m1, m2 = injection_gains(GAINS.fxo_time_pos, GAINS.fxo_eps_vel)

    def sig(e, a):
        return math.copysign(abs(e) ** a, e)

    def rhs(t, y):
        f1 = m1 * sig(y[0], 0.5) + m2 * sig(y[0], 1.5)
        f2 = 0.5 * m1 * m1 * np.sign(y[0]) + 2.0 * m1 * m2 * y[0] + 1.5 * m2 * m2 * sig(y[0], 2.0)
        return [y[1] - 2.0 * f1, -f2]

    tol = 1e-8 * max(abs(e1), abs(e2))

    def arrived(t, y):
        return max(abs(y[0]), abs(y[1])) - tol

    arrived.terminal = True
    sol = solve_ivp(rhs, (0.0, 1.0), [e1, e2], method="LSODA", rtol=1e-11, atol=1e-15, events=arrived)
    t_ode = float(sol.t_events[0][0])
    t_formula = settling_time(e1, e2)
    assert t_ode == pytest.approx(t_formula, rel=2e-4, abs=2e-5)
    assert t_formula < T_POS


def test_implicit_step_solves_its_equation_for_every_size():
    h = GAINS.fxo_period
    g = fxo_vector(GAINS, PAPER)
    b = FD.pos_a1
    m1, m2 = injection_gains(GAINS.fxo_time_pos, GAINS.fxo_eps_vel)
    step = implicit_step.py_func
    prev = -math.inf
    for innov in np.concatenate([-np.logspace(8, -14, 120), [0.0], np.logspace(-14, 8, 120)]):
        e, f1, f2 = step(innov, g, b)
        assert e >= prev  # the correction is monotone in the innovation
        prev = e
        if e == 0.0:
            assert abs(h * h * f2) <= 0.5 * h * h * m1 * m1 * (1 + 1e-12)  # inside the sign's set
            assert h * h * f2 == pytest.approx(innov, rel=1e-12, abs=1e-300)
            continue
        s = math.copysign(1.0, e)
        phi1 = s * (m1 * abs(e) ** 0.5 + m2 * abs(e) ** 1.5)
        phi2 = s * (0.5 * m1 * m1 + 2 * m1 * m2 * abs(e) + 1.5 * m2 * m2 * e * e)
        assert f1 == pytest.approx(2.0 * phi1, rel=1e-12) and f2 == pytest.approx(phi2, rel=1e-12)
        assert e + h * f1 + h * h * f2 == pytest.approx(innov, rel=1e-12)
    assert g[b + FC.h] == h


@pytest.mark.parametrize("kind", ["disturbance", "rate", "both"])
def test_discrete_estimate_is_exact_before_the_bound_over_eight_decades(kind):
    """At the engine's 1 ms step, from initial errors of 1e-2 to 1e6 (and both signs), before T."""
    worst = 0.0
    for e0 in np.logspace(-2, 6, 9):
        for sign in (1.0, -1.0):
            e1, e2 = {"disturbance": (0.0, sign * e0), "rate": (sign * e0, 0.0),
                      "both": (sign * e0 / 30.0, -sign * e0)}[kind]
            ts, err = open_loop_errors("fxo", 1.0 + e2, e1, 1.0, duration=0.6)
            t = settled_after(ts, err, 1e-9 * max(1.0, abs(e1), abs(e2)))
            worst = max(worst, t)
    assert 0.0 < worst <= T_POS


def test_inside_the_band_one_step_makes_the_estimate_exact():
    """|d - d_hat| <= h k2 mu1^2 / 2 with the rate on the measurement: exact at the next step."""
    m1, _ = injection_gains(GAINS.fxo_time_pos, GAINS.fxo_eps_vel)
    band = GAINS.fxo_period * 0.5 * m1 * m1
    ts, err = open_loop_errors("fxo", 0.9 * band, 0.0, 0.0, duration=0.01)
    assert err[0] == pytest.approx(0.9 * band) and np.all(np.abs(err[2:]) <= 1e-15)


def test_larger_steps_stay_bounded_and_the_smooth_eso_grows():
    """At 10 ms the implicit step adds a few steps to the bound, never a growth with the error;
    the smooth ESO's settling grows with the error and its explicit step diverges past 100 m/s."""
    times = []
    for e0 in (1e-1, 1e1, 1e3, 1e5):
        ts, err = open_loop_errors("fxo", 1.0, e0, 1.0, dt=0.01, duration=1.0)
        times.append(settled_after(ts, err, 1e-9 * e0, 0.01))
    assert max(times) <= T_POS + 12 * 0.01
    st = settling_table(errors=(1e-2, 1e2, 1e4))
    by = {(r["kind"], r["e0"]): r for r in st["rows"]}
    eso = [by[("disturbance", e)]["eso"] for e in (1e-2, 1e2, 1e4)]
    assert eso[0] < eso[1] < eso[2] and eso[2] > 2.5 * eso[0] and eso[2] > T_POS
    assert all(by[("disturbance", e)]["fxo"] <= T_POS for e in (1e-2, 1e2, 1e4))
    assert by[("rate", 1e4)]["eso_diverged"] and not by[("rate", 1e4)]["fxo_diverged"]
    assert by[("rate", 1e4)]["fxo"] <= T_POS


def _hover(changes, name="fxt-ibs-fxo", duration=3.0, gains=None, preset="paper"):
    sc = load_scenario("hover").with_changes(vehicle={"preset": preset}, scenario={"duration": duration}, **changes)
    return fxtquad.simulate(sc, make_controller(name, gains))


@pytest.mark.parametrize("axis,scale", [(0, 0.01), (1, 1.0), (2, -10.0)])
def test_closed_loop_force_step_estimate_enters_2pct_before_the_step_bound(axis, scale):
    f = np.zeros(3)
    f[axis] = scale * WEIGHT
    r = _hover({"disturbance": {"force": {"kind": "step", "start": 1.0, "value": f.tolist()}}})
    assert r.status.value == "completed", r.message
    w = r.t >= 1.0
    err = (r.external_force[:, axis] - r.disturbance_estimate[:, axis])[w]
    bound = STEP_CONSTANT / WORST_CASE_CONSTANT * T_POS  # from rest on the measurement
    entered = settled_after(r.t[w] - 1.0, err, 0.02 * abs(f[axis]))
    assert 0.0 < entered <= bound, (entered, bound)


def test_closed_loop_torque_step():
    tq = 0.1 * WEIGHT * PAPER.l
    r = _hover({"disturbance": {"torque": {"kind": "step", "start": 1.0, "value": [tq, 0.0, -tq]}}})
    assert r.status.value == "completed", r.message
    w = r.t >= 1.0
    bound = STEP_CONSTANT / WORST_CASE_CONSTANT * GAINS.fxo_time_att
    for i in (0, 2):
        err = (r.external_torque[:, i] - r.disturbance_estimate[:, 3 + i])[w]
        assert settled_after(r.t[w] - 1.0, err, 0.02 * tq) <= bound


def test_a_flight_builds_the_observer_for_its_controller_period():
    sc = load_scenario("hover").with_changes(scenario={"duration": 1.0}, controller={"rate": 500.0},
                                             disturbance={"force": {"kind": "step", "start": 0.2,
                                                                    "value": [0.3, 0.0, 0.0]}})
    ctrl = make_controller("fxt-ibs-fxo")
    flown = ctrl.with_period(2e-3)
    assert flown.gains.fxo_period == 2e-3 and ctrl.gains.fxo_period == GAINS.fxo_period
    p = flown.params(PAPER)
    assert p[len(p) - FD.size + FD.pos_h] == 2e-3  # the observer's block ends the parameters
    r = fxtquad.simulate(sc, ctrl)
    assert r.status.value == "completed", r.message
    w = r.t >= 0.2
    err = (r.external_force[:, 0] - r.disturbance_estimate[:, 0])[w]
    assert settled_after(r.t[w] - 0.2, err, 0.02 * 0.3) <= T_POS
    # a period given in the gains must be the flight's
    with pytest.raises(InputError, match="fxo_period"):
        fxtquad.simulate(sc, make_controller("fxt-ibs-fxo", {"fxo_period": 1e-3}))
    assert make_controller("fxt-ibs-fxo", {"fxo_period": 2e-3}).with_period(2e-3).gains.fxo_period == 2e-3


def test_constant_force_is_rejected_exactly():
    r = _hover({"disturbance": {"force": {"kind": "constant", "value": [0.0, 0.5 * WEIGHT, 0.0]}}}, duration=4.0)
    assert r.status.value == "completed", r.message
    assert abs(r.disturbance_estimate[-1, 1] - 0.5 * WEIGHT) < 1e-6 * WEIGHT
    assert np.abs(r.position[-1]).max() < 1e-4


@pytest.mark.parametrize("name", ["fxt-ibs-do", "fxt-ibs-fxo"])
def test_observer_laws_fly_the_hummingbird_as_their_base_law_does(name):
    """The input model clips to the nominal motors' limits: the cut is no disturbance (no wind-up flip)."""
    sc = load_scenario("spiral").with_changes(vehicle={"preset": "hummingbird"}, scenario={"duration": 10.0})
    r = fxtquad.simulate(sc, name)
    base = fxtquad.simulate(sc, "fxt-ibs")
    assert r.status.value == "completed", r.message
    assert math.degrees(r.metrics["max_tilt"]) < 45.0
    assert r.metrics["position_rms_after"] <= 1.5 * base.metrics["position_rms_after"] + 1e-3


def test_feasible_input_clips_as_the_motors_do():
    from fxtquad.actuators.motors import actuator_params, motor_kernel
    from fxtquad.control.observer import IM, feasible_input, input_model_vector

    veh = PRESETS["paper-limited"]
    g = input_model_vector(veh, clip=True)
    gi = input_model_vector(PAPER, clip=True)
    assert gi[IM.clip] == 0.0  # unlimited motors: nothing to clip
    rng = np.random.default_rng(2)
    p = actuator_params(veh.actuators.model_copy(update={"time_constant": 0.0}), veh.l)
    for _ in range(200):
        u = rng.normal(size=4) * [3.0, 0.02, 0.02, 0.01] + [2.6, 0, 0, 0]
        uin, sig = np.zeros(13), np.zeros(8)
        motor_kernel.py_func(0.0, np.zeros(0), u, p, uin, np.zeros(0), sig)
        got = feasible_input.py_func(*u, g, 0)
        inside = np.all((sig[:4] >= veh.force_floor) & (sig[:4] <= veh.force_limit))
        if inside:
            assert got == tuple(u)  # bit for bit: no round trip through the forces
        else:
            np.testing.assert_allclose(got, uin[:4], rtol=1e-12, atol=1e-15)
