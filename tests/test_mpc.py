"""The optimisation-based laws ``mpc`` (OSQP) and ``nmpc`` (acados, the ``mpc`` extra).

Truth checked: the linear model of ``mpc`` against eq. 6 integrated independently; the logged
motor commands of real flights inside the motor box on every step (they are constraints of the
QP, not clipped by the motors); the same flight bit for bit twice and inside a batch; a failed
solve a status, never a traceback; ``export-c`` refusing them in one line; ``nmpc``'s quaternion
and body rates against the rotation they stand for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from typer.testing import CliRunner

import fxtquad
from fxtquad.cli import app
from fxtquad.control import make_controller
from fxtquad.control.mpc import LIN_ANG, LIN_POS, LIN_RATE, LIN_VEL, MPC, command, hover_force, inverse_mixer, solve_due
from fxtquad.control.nmpc import MISSING_ACADOS, body_rates, acados_available, quaternion_of
from fxtquad.errors import InputError
from fxtquad.plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z, quadrotor_rhs, \
    plant_params
from fxtquad.plant.vehicle import PRESETS
from fxtquad.scenario import load_scenario

needs_acados = pytest.mark.skipif(not acados_available(), reason="nmpc needs acados: pip install '.[mpc]'")
REAL = ("paper-limited", "crazyflie", "hummingbird")
#: Rounding of the eq. 5 round trip (forces -> inputs -> forces) the logged commands may show [share of the box].
ROUNDING = 1e-12


def _in_box(res) -> float:
    """Largest excursion of the logged motor commands outside the vehicle's box [N] (0 inside)."""
    v = res.vehicle
    f = res.motor_commands
    lo, hi = v.force_floor, v.force_limit
    return float(max(np.max(lo - f), np.max(f - hi), 0.0))


def test_the_linear_model_is_eq6_about_hover_integrated_independently():
    veh = PRESETS["paper-physical"]  # no lag: the model's inputs act directly
    qp = MPC().with_period(1e-3).qp(veh)
    fh = hover_force(veh)
    rng = np.random.default_rng(3)
    dx = rng.uniform(-1, 1, qp.nx) * 1e-5
    dw = rng.uniform(-1, 1, 4) * 1e-4  # force steps [F_h]
    pred = qp.A @ dx + qp.B @ dw
    # eq. 6 from the same state, forces held, RK4 at 0.1 ms over Ts (yaw 0: the model's frame is the world's)
    s = np.zeros(12)
    s[[X, Y, Z]] = dx[LIN_POS:LIN_POS + 3]
    s[[DX, DY, DZ]] = dx[LIN_VEL:LIN_VEL + 3]
    s[[PHI, THETA, PSI]] = dx[LIN_ANG:LIN_ANG + 3]
    s[[DPHI, DTHETA, DPSI]] = dx[LIN_RATE:LIN_RATE + 3]
    uin = np.zeros(13)
    uin[:4] = command(fh + dw * fh, veh)
    p = plant_params(veh)
    h, n = 1e-4, int(round(qp.ts / 1e-4))
    f = lambda y: (lambda d: (quadrotor_rhs.py_func(0.0, y, uin, p, d), d)[1])(np.zeros(12))  # noqa: E731
    for _ in range(n):
        k1 = f(s); k2 = f(s + 0.5 * h * k1); k3 = f(s + 0.5 * h * k2); k4 = f(s + h * k3)  # noqa: E702
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    got = np.concatenate([s[[X, Y, Z]], s[[DX, DY, DZ]], s[[PHI, THETA, PSI]], s[[DPHI, DTHETA, DPSI]]])
    scale = np.abs(pred - dx).max()
    assert np.abs(got - pred).max() <= 1e-3 * scale  # equal to first order (second-order terms ~1e-8 of it)


def test_solve_times_are_the_multiples_of_ts_whatever_the_controller_period():
    for period in (1e-3, 4e-3):
        due = [k for k in range(200) if solve_due(k * period, period, 0.04)]
        assert due == [k for k in range(200) if (k * period) % 0.04 < period - 1e-12 or abs((k * period) % 0.04
                                                                                         - 0.04) < 1e-12]


def _spiral(preset, seconds=4.0):
    return load_scenario("spiral").with_changes(vehicle={"preset": preset}, scenario={"duration": seconds},
                                                 output={"log_every": 1})


@pytest.mark.parametrize("preset", REAL)
def test_mpc_motor_commands_stay_inside_the_box_on_every_step(preset):
    res = fxtquad.simulate(_spiral(preset), "mpc")
    assert res.status.value == "completed", res.message
    assert _in_box(res) <= ROUNDING * res.vehicle.force_limit
    if preset == "paper-limited":  # the box binds (a 1-cm arm: its roll needs whole motors; the law is not timid)
        f = res.motor_commands
        assert np.isclose(f, res.vehicle.force_limit, rtol=1e-9).any() and np.isclose(f, res.vehicle.force_floor,
                                                                                      atol=1e-12).any()
    assert np.degrees(res.metrics["max_tilt"]) < 60.0


def test_mpc_same_flight_bit_for_bit_twice_and_in_a_batch():
    from fxtquad.simulation.batch import fly_batch

    sc = _spiral("crazyflie", 2.0)
    a = fxtquad.simulate(sc, "mpc")
    b = fxtquad.simulate(sc, "mpc")
    assert np.array_equal(a.states, b.states) and np.array_equal(a.motor_commands, b.motor_commands)
    other = _spiral("hummingbird", 2.0)
    ctrl = make_controller("mpc")  # one object flies both: its solver keeps nothing between flights
    alone = fly_batch([(sc, make_controller("mpc"))])[0]
    rows = fly_batch([(other, ctrl), (sc, ctrl)])
    assert rows[1].steps == alone.steps
    for k, v in alone.metrics.items():
        assert rows[1].metrics[k] == v or (v != v and rows[1].metrics[k] != rows[1].metrics[k]), k


def test_a_failed_solve_is_a_non_finite_command_not_an_exception():
    veh = PRESETS["crazyflie"]
    c = MPC().with_period(1e-3)
    x = np.zeros(12)
    x[X] = np.nan
    u, dxc, aux = c.compute(0.0, x, c.initial_state(np.zeros(12), np.zeros(18), veh), np.zeros(18), veh)
    assert np.isnan(u).all()


@pytest.mark.parametrize("name", ["mpc", "nmpc"])
def test_export_c_refuses_them_in_one_line(name, tmp_path):
    if name == "nmpc" and not acados_available():
        pytest.skip("nmpc needs acados")
    res = CliRunner().invoke(app, ["export-c", "--controller", name, "--out", str(tmp_path / "c")])
    assert res.exit_code == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "no dependency-free C export" in res.stderr


def test_nmpc_without_acados_says_how_to_install_it(monkeypatch):
    import sys

    from fxtquad.control import nmpc

    monkeypatch.setitem(sys.modules, "acados", None)  # import acados raises ImportError
    with pytest.raises(InputError, match=r"pip install 'fxtquad\[mpc\]'"):
        nmpc.NMPC()
    assert "\n" not in MISSING_ACADOS


def test_quaternion_and_body_rates_of_the_eq7_state():
    rng = np.random.default_rng(5)
    for _ in range(20):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        q = quaternion_of(phi, theta, psi)
        w, x, y, z = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        cz, sz, cy, sy, cx, sx = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta), math.cos(phi), \
            math.sin(phi)
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        assert np.allclose(R, Rz @ Ry @ Rx, atol=1e-12)
        # body rates: R^T dR/dt = [w]x, by finite differences of the Euler angles
        rates = rng.uniform(-2, 2, 3)
        s = np.zeros(12)
        s[[PHI, THETA, PSI]] = phi, theta, psi
        s[[DPHI, DTHETA, DPSI]] = rates
        h = 1e-6
        Rh = (lambda a, b, c: Rz_(c) @ Ry_(b) @ Rx_(a))
        W = Rh(phi, theta, psi).T @ (Rh(*(np.array([phi, theta, psi]) + h * rates)) - Rh(phi, theta, psi)) / h
        assert np.allclose(body_rates(s), [W[2, 1], W[0, 2], W[1, 0]], atol=1e-5)


def Rz_(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def Ry_(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def Rx_(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


@needs_acados
@pytest.mark.slow
@pytest.mark.parametrize("preset", REAL)
def test_nmpc_motor_commands_stay_inside_the_box_on_every_step(preset):
    res = fxtquad.simulate(_spiral(preset), "nmpc")
    assert res.status.value == "completed", res.message
    assert _in_box(res) <= ROUNDING * res.vehicle.force_limit
    assert np.degrees(res.metrics["max_tilt"]) < 60.0


def _nominal_jobs(name, task=None, vehicle=None):
    """Sample 0 of every nominal cell of the suite's test split (one task / vehicle if given)."""
    from fxtquad.bench.suite import load_suite

    suite = load_suite()
    return [j for j in suite.jobs("test", name) if j.condition == "nominal" and j.sample == 0
            and (task is None or j.task == task) and (vehicle is None or j.vehicle == vehicle)]


#: The one nominal cell beyond the motors: the fast eight on paper-limited (see the test below).
BEYOND_THE_MOTORS = ("paper-limited", "eight-fast")


def _fly_nominal(name, jobs):
    for job in jobs:
        res = fxtquad.simulate(job.scenario.with_changes(output={"log_every": 1}), name)
        assert res.status.value == "completed", (job.id, res.message)
        assert _in_box(res) <= ROUNDING * res.vehicle.force_limit, job.id  # every step, every motor
        if (job.vehicle, job.task) != BEYOND_THE_MOTORS:
            assert res.metrics["max_position_error"] < 2.0, job.id  # the suite's success rule (FAIL_DISTANCE)


def test_the_fast_eight_needs_more_roll_acceleration_than_paper_limited_s_motors_give():
    """Why no law is held to the 2 m rule there: the lemniscate's roll ``phi_r = -a_y / g`` has the peak
    acceleration ``(R/2) (2w)^4 / g``; the motors give at most ``k l (force_limit - force_floor) / Jx``."""
    job = _nominal_jobs("fxt-ibs-sat", BEYOND_THE_MOTORS[1], BEYOND_THE_MOTORS[0])[0]
    ref = job.scenario.reference
    veh = PRESETS["paper-limited"]
    w = 2 * math.pi / ref.period
    needed = (ref.radius / 2) * (2 * w) ** 4 / veh.g
    available = veh.moment_gain * veh.l * (veh.force_limit - veh.force_floor) / veh.Jx
    assert needed > 5 * available  # 7.4 against 1.3 rad/s^2
    medium = _nominal_jobs("fxt-ibs-sat", "eight-medium", "paper-limited")[0].scenario.reference
    assert (medium.radius / 2) * (4 * math.pi / medium.period) ** 4 / veh.g < 1.2 * available  # the medium one: ~x1.1


@pytest.mark.parametrize("name", ["mpc", pytest.param("nmpc", marks=needs_acados)])
def test_the_slow_nominal_eight_on_the_crazyflie_completes_inside_the_box(name):
    _fly_nominal(name, _nominal_jobs(name, "eight-slow", "crazyflie-nb"))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mpc", pytest.param("nmpc", marks=needs_acados)])
def test_every_nominal_suite_task_on_every_vehicle_completes_inside_the_box(name):
    """Sample 0 of all 21 nominal cells: completed, every motor command in the box on every step, and
    within the suite's 2 m of the reference on all but the fast eight on paper-limited (beyond its motors)."""
    from fxtquad.bench.suite import load_suite

    jobs = _nominal_jobs(name)
    assert {j.vehicle for j in jobs} == set(load_suite().vehicles) and len({j.task for j in jobs}) == 7
    _fly_nominal(name, jobs)


@pytest.mark.parametrize("name", ["mpc", pytest.param("nmpc", marks=needs_acados)])
def test_the_motor_estimate_is_the_force_the_delayed_lagged_motors_make(name):
    """With an input delay and a lag in the nominal model, the declared estimate follows the command that
    reaches the motors (the one issued ``d`` before), so it matches the logged motor forces; the lag of the
    undelayed commands (what the estimate would be without the delay) does not."""
    sc = _spiral("paper-limited", 2.0).with_changes(actuators={"delay": 0.02})
    res = fxtquad.simulate(sc, name)
    assert res.status.value == "completed" and res.vehicle.actuators.delay == 0.02
    names = res.controller_state_names
    est = res.controller_states[:, [names.index(f"motor_F{j + 1}") for j in range(4)]]
    motors = res.motor_forces
    err = np.abs(est - motors)[2:].max()  # (the first logged row is before the first solve set it)
    assert err < 0.01 * res.vehicle.force_limit
    issued = res.inputs @ inverse_mixer(res.vehicle.l).T  # the law's commands as it issued them (eq. 5 inverted)
    tau, dt = res.vehicle.actuators.time_constant, res.dt
    undelayed = np.empty_like(issued)
    undelayed[0] = issued[0]
    for k in range(len(issued) - 1):
        undelayed[k + 1] = undelayed[k] + dt / tau * (issued[k] - undelayed[k])
    assert np.abs(undelayed - motors)[2:].max() > 5 * err


@needs_acados
def test_a_failed_nmpc_solve_is_quiet_on_stdout_and_still_a_non_finite_command(capfd):
    veh = PRESETS["crazyflie"]
    c = make_controller("nmpc").with_period(1e-3)
    x = np.zeros(12)
    x[X] = np.nan
    u, _, _ = c.compute(0.05, x, c.initial_state(np.zeros(12), np.zeros(18), veh), np.zeros(18), veh)
    assert np.isnan(u).all() and c.rti(veh).status != 0  # acados' own status kept
    out = capfd.readouterr().out
    assert "QP solver returned error" not in out and out == ""


@needs_acados
def test_nmpc_same_flight_bit_for_bit_twice_and_in_a_batch():
    from fxtquad.simulation.batch import fly_batch

    sc = _spiral("crazyflie", 1.0)
    a = fxtquad.simulate(sc, "nmpc")
    b = fxtquad.simulate(sc, "nmpc")
    assert a.status.value == "completed"
    assert np.array_equal(a.states, b.states) and np.array_equal(a.motor_commands, b.motor_commands)
    ctrl = make_controller("nmpc")  # one object (one acados solver per vehicle) flies both
    alone = fly_batch([(sc, make_controller("nmpc"))])[0]
    rows = fly_batch([(_spiral("hummingbird", 1.0), ctrl), (sc, ctrl)])
    assert rows[1].steps == alone.steps
    for k, v in alone.metrics.items():
        assert rows[1].metrics[k] == v or (v != v and rows[1].metrics[k] != rows[1].metrics[k]), k


def test_flat_attitude_is_the_thrust_direction_and_the_heading():
    from fxtquad.control.nmpc import flat_attitude

    rng = np.random.default_rng(1)
    acc, yaw = rng.normal(0.0, 4.0, (40, 3)), np.cumsum(rng.uniform(-0.5, 0.5, 40)) * 4  # yaw past +-pi
    q = flat_attitude(acc, yaw, 9.81)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)  # one sign along the rows
    for qi, a, psi in zip(q, acc, yaw):
        w, x, y, z = qi
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        thrust = a + [0.0, 0.0, 9.81]
        assert np.allclose(R[:, 2], thrust / np.linalg.norm(thrust), atol=1e-13)
        assert abs(R[:, 1] @ [math.cos(psi), math.sin(psi), 0.0]) < 1e-13  # body x in the heading's plane
        assert R[:, 0] @ [math.cos(psi), math.sin(psi), 0.0] > 0


@needs_acados
def test_the_rollout_model_is_the_rigid_body_of_eq6_rotated():
    """The compiled roll-out (the model acados integrates) against eq. 6 integrated finely from the same state."""
    from fxtquad.control.nmpc import _roll_out

    veh = PRESETS["paper-physical"]  # no lag
    rti = make_controller("nmpc").with_period(1e-3).rti(veh)
    x = np.zeros(12)
    x[[PHI, THETA, PSI]] = 0.2, -0.1, 0.3
    x[[DPHI, DTHETA, DPSI]] = 0.5, -0.3, 0.2
    x[[DX, DY, DZ]] = 0.4, -0.2, 0.1
    r = np.zeros(18)
    forces = hover_force(veh) * np.array([1.02, 0.99, 1.01, 0.98])
    s0 = rti.state(x, r, None, None, False)
    pred = _roll_out(s0, np.tile(forces / rti.fh, (1, 1)), 0.02, 20, rti.par)[1]
    uin = np.zeros(13)
    uin[:4] = command(forces, veh)
    p = plant_params(veh)
    h, n = 1e-5, 2000
    f = lambda y: (lambda d: (quadrotor_rhs.py_func(0.0, y, uin, p, d), d)[1])(np.zeros(12))  # noqa: E731
    s = x.copy()
    for _ in range(n):
        k1 = f(s); k2 = f(s + 0.5 * h * k1); k3 = f(s + 0.5 * h * k2); k4 = f(s + h * k3)  # noqa: E702
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(pred[0:3], s[[X, Y, Z]], atol=1e-7)
    assert np.allclose(pred[7:10], s[[DX, DY, DZ]], atol=1e-6)
    # eq. 6 writes the moments as Euler-angle accelerations: the rigid body's gyroscopic and kinematic
    # terms differ from it at second order in the rates (1e-5 of the quaternion over these 20 ms)
    assert np.allclose(pred[3:7], quaternion_of(s[PHI], s[THETA], s[PSI]), atol=5e-5)
