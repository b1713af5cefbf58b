"""The smooth disturbance observer (control/observer.py: an ESO) and fxt-ibs-do / fxt-ibs-sat-do.

Truth: the Lyapunov certificate is checked by linear algebra; the open-loop observer is fed
the closed-form rate of a known signal; closed loop, the estimate is compared with the true
force the environment logs (fd_*); the hover targets with the shipped metrics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fxtquad
from fxtquad.control import make_controller
from fxtquad.control.observer import (LYAPUNOV_P, OD, ObserverGains, eso_channel, injection, observer_vector,
                                      polyakov_bound, residual_bound, settling_bound)
from fxtquad.metrics import recovery_time
from fxtquad.plant.vehicle import PRESETS
from fxtquad.scenario import load_scenario

PAPER = PRESETS["paper"]
WEIGHT = PAPER.m * PAPER.g
DT = 1e-3
_eso = eso_channel.py_func
_psi = injection.py_func


def test_lyapunov_certificate_of_the_scaled_error_dynamics():
    a = np.array([[-3.0, 1, 0], [-3, 0, 1], [-1, 0, 0]])
    k = np.array([3.0, 3, 1])
    p = np.array(LYAPUNOV_P)
    assert np.all(np.linalg.eigvalsh(p) > 0)
    np.testing.assert_allclose(p @ k, [1.0, 0.0, 0.0], atol=1e-15)  # P K = C': the sector term cancels
    assert np.linalg.eigvalsh(a.T @ p + p @ a + p).max() <= 1e-12  # A'P + PA <= -P
    pinv = np.linalg.inv(p)
    assert pinv[1, 1] == pytest.approx(5.0) and p[2, 2] == 6.0
    # the linear part's poles are the triple pole at -1 (scaled time)
    np.testing.assert_allclose(np.poly(a), [1, 3, 3, 1], atol=1e-12)


def test_injection_is_finite_odd_and_above_linear():
    eps = 0.05
    ka, kb = 0.5 * math.sqrt(eps), 0.5 / math.sqrt(eps)
    assert _psi(0.0, ka, kb, eps) == 0.0
    h = 1e-7
    assert (_psi(h, ka, kb, eps) - _psi(-h, ka, kb, eps)) / (2 * h) == pytest.approx(1.0, rel=1e-6)  # psi'(0) = 1
    es = np.concatenate([-np.logspace(-12, 6, 400), np.logspace(-12, 6, 400)])
    for e in es:
        p = _psi(e, ka, kb, eps)
        assert math.isfinite(p)
        assert p == -_psi(-e, ka, kb, eps)
        assert p / e >= 1.0 - 1e-12  # psi = e + psi_h with e psi_h >= 0 (the sector of the certificate)
    big = 1e4
    assert _psi(big, ka, kb, eps) == pytest.approx(kb * big ** 1.5, rel=1e-3)  # the |e|^(3/2) limit


def test_settling_bound_closed_form_and_polyakov():
    gn = ObserverGains()
    w0 = gn.obs_bw_pos
    # start on the measurement with d_hat = 0: V0 = 2 (d/w0)^2, amp = sqrt(10) d
    t = settling_bound(gn, disturbance_error=1.0, tolerance=0.02)
    assert t == pytest.approx(2 * math.log(math.sqrt(10) / 0.02) / w0, rel=1e-12)
    assert settling_bound(gn, disturbance_error=1.0, tolerance=10.0) == 0.0
    assert residual_bound(gn, accel_max=1.0) == pytest.approx(2 * math.sqrt(30) / w0 ** 2)
    assert polyakov_bound(1.0, 1.0, 0.5, 1.5) == pytest.approx(4.0)
    with pytest.raises(ValueError):
        polyakov_bound(1.0, 1.0, 1.5, 0.5)


def _true_rate(kind, amp, f, t, t_step):
    """Closed-form rate w(t) and disturbance d(t) [per unit mass] with input v = 0.3 sin(3t)."""
    w = 0.1 * (1.0 - math.cos(3.0 * t))
    if kind == "constant":
        return w + amp * t, amp
    if kind == "step":
        return w + amp * max(0.0, t - t_step), (amp if t >= t_step else 0.0)
    om = 2 * math.pi * f
    return w + amp * (1.0 - math.cos(om * t)) / om, amp * math.sin(om * t)


def _run_open_loop(gains, kind, amp, f, e1_0, dhat_0, t_end, t_step=0.5, mass=PAPER.m):
    """The observer's x channel on Euler steps of DT (the engine's), fed with the exact rate."""
    g = observer_vector(gains, PAPER)
    b = OD.pos_l1
    w_true0, _ = _true_rate(kind, amp, f, 0.0, t_step)
    wh, dh, dr = w_true0 - e1_0, dhat_0 * mass, 0.0
    n = int(round(t_end / DT))
    err = np.empty(n)
    ts = np.arange(n) * DT
    for k in range(n):
        t = ts[k]
        w, d = _true_rate(kind, amp, f, t, t_step)
        err[k] = d - dh / mass
        v = 0.3 * math.sin(3.0 * t)
        a, bdot, c = _eso(w - wh, v, dh, dr, mass, 1.0 / mass, g, b)
        wh, dh, dr = wh + DT * a, dh + DT * bdot, dr + DT * c
    return ts, err


def _last_outside(ts, err, tol):
    out = np.abs(err) > tol
    return float(ts[np.nonzero(out)[0][-1]] + DT) if out.any() else 0.0


@pytest.mark.parametrize("scale", [0.01, 0.1, 1.0, 10.0])
@pytest.mark.parametrize("kind", ["constant", "step"])
def test_open_loop_constant_and_step_enter_2pct_before_the_bound(kind, scale):
    gn = ObserverGains()
    amp = scale * PAPER.g  # disturbance / mass: scale x the weight
    t_step = 0.5
    for e1_0 in (-0.5, 0.0, 0.5):  # initial rate-estimate error [m/s]
        for rel in (-1.0, 0.0, 1.0):  # initial d_hat, relative to the disturbance
            d0 = rel * amp if kind == "constant" else 0.0
            if kind == "step" and (rel != 0.0 or e1_0 != 0.0):
                continue  # a step finds the observer at rest on the measurement (initial errors: "constant")
            tol = 0.02 * amp
            if kind == "constant":
                bound = settling_bound(gn, rate_error=abs(e1_0), disturbance_error=abs(amp - d0), tolerance=tol)
                t0 = 0.0
            else:  # converged before the step? then the step alone counts
                pre = settling_bound(gn, rate_error=abs(e1_0), disturbance_error=0.0, tolerance=1e-9 * amp)
                assert pre < t_step, "test set-up: the observer must settle before the step"
                bound = settling_bound(gn, disturbance_error=amp, tolerance=tol)
                t0 = t_step
            ts, err = _run_open_loop(gn, kind, amp, 0.0, e1_0, d0, t0 + bound + 0.3, t_step)
            entered = _last_outside(ts, err, tol) - t0
            assert entered <= bound, (kind, scale, e1_0, rel, entered, bound)


@pytest.mark.parametrize("scale", [0.01, 1.0, 10.0])
@pytest.mark.parametrize("freq", [0.1, 0.3, 1.0])
def test_open_loop_sine_enters_its_stated_band_before_the_bound(freq, scale):
    """Default gains: the rigorous claim, |d - d_hat| <= 2 % amplitude + residual_bound after the bound."""
    gn = ObserverGains()
    amp = scale * PAPER.g
    om = 2 * math.pi * freq
    res = residual_bound(gn, accel_max=om * om * amp)
    tol = 0.02 * amp
    for e1_0 in (-0.5, 0.0, 0.5):
        bound = settling_bound(gn, rate_error=abs(e1_0), disturbance_error=0.0, disturbance_rate_error=om * amp,
                               tolerance=tol)
        ts, err = _run_open_loop(gn, "sine", amp, freq, e1_0, 0.0, bound + 1.5 / freq)
        assert _last_outside(ts, err, tol + res) <= bound


def test_sine_2pct_band_needs_the_bandwidth_the_residual_bound_names():
    """The issue's 2 % for sines of 0.1-1 Hz: met with obs_bw_pos = 150 rad/s (residual bound
    < 2 % at 1 Hz), measured; at the default 30 rad/s it is met up to about 0.3 Hz only."""
    fast = ObserverGains(obs_bw_pos=150.0)
    for freq in (0.1, 0.5, 1.0):
        for scale in (0.01, 1.0, 10.0):
            amp = scale * PAPER.g
            om = 2 * math.pi * freq
            tol = 0.02 * amp
            res = residual_bound(fast, accel_max=om * om * amp)
            assert res < tol
            bound = settling_bound(fast, disturbance_rate_error=om * amp, tolerance=tol - res)
            ts, err = _run_open_loop(fast, "sine", amp, freq, 0.0, 0.0, bound + 1.5 / freq)
            assert _last_outside(ts, err, tol) <= bound
    # default gains: the measured band at 1 Hz is far above 2 % (what the trade-off costs)
    ts, err = _run_open_loop(ObserverGains(), "sine", 1.0, 1.0, 0.0, 0.0, 4.0)
    assert np.abs(err[ts > 2.0]).max() > 0.05


def _hover(changes, name="fxt-ibs-do", preset="paper", duration=4.0, gains=None):
    sc = load_scenario("hover").with_changes(vehicle={"preset": preset}, scenario={"duration": duration},
                                             **changes)
    ctrl = make_controller(name, gains)
    return fxtquad.simulate(sc, ctrl)


@pytest.mark.parametrize("axis,scale", [(0, 0.01), (0, 0.1), (1, 1.0), (2, -10.0)])
def test_closed_loop_force_step_estimate_enters_2pct_before_the_bound(axis, scale):
    """fxt-ibs-do on the paper vehicle (exact model, noise-free): dhat_* vs the logged fd_*."""
    f = np.zeros(3)
    f[axis] = scale * WEIGHT  # 10x the weight only downwards: the ideal motors can hold it
    t_step = 1.0
    r = _hover({"disturbance": {"force": {"kind": "step", "start": t_step, "value": f.tolist()}}})
    assert r.status.value == "completed", r.message
    gn = ObserverGains()
    tol = 0.02 * abs(f[axis])
    bound = settling_bound(gn, disturbance_error=abs(f[axis]) / PAPER.m, tolerance=tol / PAPER.m)
    est = r.disturbance_estimate[:, axis]
    true = r.external_force[:, axis]
    w = r.t >= t_step
    entered = _last_outside(r.t[w], (true - est)[w], tol) - t_step
    assert 0.0 < entered <= bound, (entered, bound)
    others = [i for i in range(3) if i != axis]
    assert np.abs(r.disturbance_estimate[:, others][r.t >= t_step + bound]).max() <= tol  # no cross-talk


def test_closed_loop_torque_step_and_constant_force():
    gn = ObserverGains()
    tq = 0.1 * WEIGHT * PAPER.l  # a tenth of the weight on the arm
    r = _hover({"disturbance": {"torque": {"kind": "step", "start": 1.0, "value": [tq, 0.0, -tq]},
                                "force": {"kind": "constant", "value": [0.0, 0.5 * WEIGHT, 0.0]}}})
    assert r.status.value == "completed", r.message
    est = r.disturbance_estimate
    tol_f = 0.02 * 0.5 * WEIGHT
    bound_f = settling_bound(gn, disturbance_error=0.5 * PAPER.g, tolerance=0.02 * 0.5 * PAPER.g)
    assert _last_outside(r.t, r.external_force[:, 1] - est[:, 1], tol_f) <= bound_f
    w = r.t >= 1.0
    for i, jj in ((3, PAPER.Jx), (5, PAPER.Jz)):
        bound = settling_bound(gn, channel="att", disturbance_error=tq / jj, tolerance=0.02 * tq / jj)
        entered = _last_outside(r.t[w], (r.external_torque[:, i - 3] - est[:, i])[w], 0.02 * tq) - 1.0
        assert entered <= bound


def test_closed_loop_sine_force_with_the_fast_observer():
    gains = {"obs_bw_pos": 150.0}
    amp = 0.5 * WEIGHT
    r = _hover({"disturbance": {"force": {"kind": "sine", "amplitude": [amp, 0.0, 0.0], "frequency": 1.0}}},
               gains=gains, duration=3.0)
    fast = ObserverGains(**gains)
    om = 2 * math.pi
    tol = 0.02 * amp
    res = residual_bound(fast, accel_max=om * om * amp / PAPER.m) * PAPER.m
    bound = settling_bound(fast, disturbance_rate_error=om * amp / PAPER.m, tolerance=(tol - res) / PAPER.m)
    assert _last_outside(r.t, r.external_force[:, 0] - r.disturbance_estimate[:, 0], tol) <= bound


def _step_runs(preset, names, duration):
    out = {}
    for n in names:
        r = _hover({"disturbance": {"force": {"kind": "step", "start": 5.0, "value": [0.3, 0.0, 0.0]}}}, n, preset,
                   duration)
        assert r.status.value == "completed", r.message
        out[n] = r
    return out


def _steady(r, last=2.0):
    e = np.linalg.norm(r.position - r.references[:, :3], axis=1)
    return float(e[r.t >= r.t[-1] - last].max())


def test_hover_step_paper_fxt_ibs_do_recovers_in_under_half_the_time():
    runs = _step_runs("paper", ("fxt-ibs", "fxt-ibs-do"), 15.0)
    base, do = runs["fxt-ibs"], runs["fxt-ibs-do"]
    # 0.01 m: neither leaves the band (0.3 N is 2.3 % of the paper vehicle's weight): both 0
    assert recovery_time(do.t, do.position, [5.0], 0.01) <= 0.5 * recovery_time(base.t, base.position, [5.0], 0.01)
    # the band both leave: 1 mm
    t_base = recovery_time(base.t, base.position, [5.0], 1e-3)
    t_do = recovery_time(do.t, do.position, [5.0], 1e-3)
    assert t_base > 0.5 and t_do < 0.5 * t_base
    assert np.abs(do.position).max() < 0.5 * np.abs(base.position).max()  # and a smaller peak
    assert _steady(do) < 1e-4


def test_hover_step_paper_limited_fxt_ibs_sat_do_recovers_where_fxt_ibs_sat_does_not():
    runs = _step_runs("paper-limited", ("fxt-ibs-sat", "fxt-ibs-sat-do"), 30.0)
    base, do = runs["fxt-ibs-sat"], runs["fxt-ibs-sat-do"]
    t_base = recovery_time(base.t, base.position, [5.0], 0.01)
    t_do = recovery_time(do.t, do.position, [5.0], 0.01)
    assert t_base == math.inf  # fxt-ibs-sat stays ~1.1 m off (its integrator is outside its band)
    assert t_do < 0.5 * 25.0  # within half of the remaining flight
    assert _steady(do) < 1e-4


def test_dhat_columns_are_written_and_a_do_law_rejects_a_wrong_mass(tmp_path):
    sc = load_scenario("hover").with_changes(scenario={"duration": 3.0}, model={"mass_scale": 1.2})
    r = fxtquad.simulate(sc, "fxt-ibs-do")
    # lumped disturbance of a 20 % heavier model at hover: m_model (g - g m_model/m... ) ->
    # the plant accelerates by u1/m - g with u1 = m_model g: d = (u1/m_model - u1/m) ... in N
    # of the model: D = m_model * (g - u1/m)
    u1 = r.inputs[-1, 0]
    m_true, m_model = PAPER.m, 1.2 * PAPER.m
    expected = m_model * (u1 / m_true - u1 / m_model)
    assert r.signals["dhat_z"][-1] == pytest.approx(expected, rel=1e-6)
    assert abs(r.position[-1, 2]) < 1e-6
    r.save(tmp_path / "run")
    head = (tmp_path / "run" / "timeseries.csv").read_text().splitlines()[0].split(",")
    for n in ("dhat_x", "dhat_y", "dhat_z", "dhat_phi", "dhat_theta", "dhat_psi", "fd_x", "td_x"):
        assert n in head


def test_drag_force_is_the_plants_drag():
    """drag_force (the truth of the estimate-vs-truth figure) against the plant kernel itself."""
    from fxtquad.plant.quadrotor import DX, DY, DZ, drag_force, plant_params, quadrotor_rhs

    rng = np.random.default_rng(3)
    c = (0.01, 0.02, 0.03)
    for _ in range(20):
        x = rng.normal(size=12)
        u = np.zeros(13)
        u[0] = 2.0
        u[4:7] = rng.normal(size=3) * 3
        on, off = np.zeros(12), np.zeros(12)
        quadrotor_rhs.py_func(0.0, x, u, plant_params(PAPER, c, True), on)
        quadrotor_rhs.py_func(0.0, x, u, plant_params(PAPER), off)
        np.testing.assert_allclose(drag_force(x[None], u[None, 4:7], c)[0], (on - off)[[DX, DY, DZ]] * PAPER.m,
                                   rtol=1e-12, atol=1e-15)


def test_wind_target_verdict_logic():
    from fxtquad.experiments.observer import wind_target

    def row(c, v, fail=0):
        return {"condition": "wind-limited", "controller": c, "failures": fail, "median": {"position_rms_after": v}}

    met = wind_target({"rows": [row("fxt-ibs-sat-do", 1.0), row("fxt-ibs-sat", 2.5), row("pid", math.nan)]})
    assert met["met"] and met["ratio"] == 2.5 and met["beats_every_other"]
    low = wind_target({"rows": [row("fxt-ibs-sat-do", 1.0), row("fxt-ibs-sat", 1.5), row("pid", 3.0)]})
    assert not low["met"] and "1.50 < 2" in low["why_not"]
    beaten = wind_target({"rows": [row("fxt-ibs-sat-do", 1.0), row("fxt-ibs-sat", 3.0), row("se3", 0.5)]})
    assert not beaten["met"] and not beaten["beats_every_other"]


def test_gust_window_curve_leaves_out_the_window_after_each_gust():
    """Synthetic flights: a gust (horizontal force above the authority) over [12, 13) s."""
    from types import SimpleNamespace

    from fxtquad.experiments.observer import gust_window_curve

    t = np.round(np.arange(0.0, 20.0, 0.1), 10)
    force = np.zeros((len(t), 3))
    gust = (t >= 12.0) & (t < 13.0)
    force[gust, 0] = 1.0

    def run(err_in, err_out, until, failed=False):
        e = np.where((t >= 12.0) & (t < until), err_in, err_out)
        pos = np.zeros((len(t), 3))
        pos[:, 0] = e
        return SimpleNamespace(t=t, position=pos, references=np.zeros((len(t), 18)), states=np.zeros((len(t), 12)),
                               wind=np.zeros((len(t), 3)), external_force=force, metrics={"failed": failed},
                               scenario=SimpleNamespace(aero=SimpleNamespace(active=False, drag=(0.0, 0.0, 0.0))))

    do, base = run(1.0, 0.1, 14.0), run(2.0, 0.2, 16.0)
    curve = gust_window_curve(do, base, authority=0.5, skip=10.0, windows=(0.0, 3.0))
    after = t >= 10.0
    assert curve["gust_share"] == pytest.approx(np.mean(gust[after]))
    for k, w in enumerate((0.0, 3.0)):
        keep = after & ~gust & ~((t >= 12.0) & (t <= 12.9 + w + 1e-9))
        rms = [float(np.sqrt(np.mean(r.position[keep, 0] ** 2))) for r in (do, base)]
        assert curve["rms_do"][k] == pytest.approx(rms[0]) and curve["rms_base"][k] == pytest.approx(rms[1])
        assert curve["kept"][k] == pytest.approx(np.mean(keep[after]))
    assert curve["ratio"][1] == pytest.approx(2.0)  # 3 s after the gust both are back to their floor
    assert curve["ratio"][0] > 2.0  # counting [13, 16) weighs base's longer recovery
    assert (curve["failed_do"], curve["failed_base"]) == (False, False)
    # a flight that failed is named in the report's text beside the curve
    from fxtquad.experiments.observer import BASE_LAW, gust_blocks

    failed = gust_window_curve(do, run(2.0, 0.2, 16.0, failed=True), authority=0.5, skip=10.0, windows=(0.0, 3.0))
    assert failed["failed_base"] and not failed["failed_do"]
    assert f"In this seed {BASE_LAW} fails" in gust_blocks(failed)[0].text
    assert "fails" not in gust_blocks(curve)[0].text
