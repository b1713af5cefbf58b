"""The paper's law: the printed equations and the intended reading, term by term."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fxtquad
from fxtquad.control.paper import PaperIntended, PaperLiteral, first_stage, inv, second_stage
from fxtquad.plant import PAPER, X
from fxtquad.reference import REF_SIZE


@pytest.mark.parametrize("e,i", [(0.3, 0.2), (-0.7, 0.05), (2.0, -1.0)])
def test_first_stage_is_eq14(e, i):
    k, yd = 1.0, 0.4
    printed = yd + (np.sign(e) + e ** 4 + np.sign(i) + i ** 4 + k * e * i) / e
    intended = yd + (abs(e) + e ** 4 + abs(i) + i ** 4 + k * e * i) / e
    assert first_stage(e, i, yd, k, True, True, 1e-6) == pytest.approx(printed, rel=1e-4)
    assert first_stage(e, i, yd, k, False, True, 1e-6) == pytest.approx(intended, rel=1e-4)
    assert first_stage(e, i, yd, k, True, False, 1e-6) == pytest.approx(yd + (np.sign(e) + e ** 4) / e, rel=1e-4)


def test_second_stage_literal_pushes_one_way_and_intended_towards_zero():
    # printed: e1' = -(sgn(e1)/e1 + e1^3): -1/|e1| for both signs, so it cannot restore zero
    for e1 in (0.3, -0.3):
        assert second_stage(e1, True, 1e-6) - e1 ** 3 == pytest.approx(1 / abs(e1), rel=1e-4)
        assert second_stage(e1, False, 1e-6) == pytest.approx(math.copysign(1, e1) + e1 ** 3)


def test_regularised_inverse_is_finite_at_zero_and_exact_away_from_it():
    assert inv(0.0, 1e-6) == 0.0
    assert inv(0.5, 1e-6) == pytest.approx(2.0, rel=1e-5)


def _desired(ctrl, dx):
    x = np.zeros(12)
    x[X] = -dx  # the vehicle is dx behind a hover reference at the origin
    r = np.zeros(REF_SIZE)
    xc = ctrl.initial_state(x, r, PAPER)
    _, _, aux = ctrl.compute(0.0, x, xc, r, PAPER)
    return aux


def test_eq78_as_printed_never_commands_pitch_at_zero_yaw():
    phi_d, theta_d = _desired(PaperLiteral(), 0.5)
    assert theta_d == 0.0  # sin(psi) = 0 kills the only term: x is uncontrollable (E12)
    phi_i, theta_i = _desired(PaperIntended(), 0.5)
    assert theta_i > 0.01  # pitch forward to chase +x


def test_intended_eq78_inverts_the_corrected_model():
    # for psi != 0, (u_x cos psi + u_y sin psi)/cos phi_d recovers theta from the corrected u_x, u_y
    phi, theta, psi = 0.1, -0.2, 0.7
    ux = math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)
    uy = math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)
    assert math.asin(ux * math.sin(psi) - uy * math.cos(psi)) == pytest.approx(phi)
    assert math.asin((ux * math.cos(psi) + uy * math.sin(psi)) / math.cos(phi)) == pytest.approx(theta)
    # and the printed form (with the sin psi division) agrees only because psi != 0 here
    printed = math.asin((uy + math.sin(phi) * math.cos(psi)) / (math.cos(phi) * math.sin(psi)))
    assert printed == pytest.approx(theta)


@pytest.mark.parametrize("ctrl", [PaperLiteral(), PaperIntended(), PaperLiteral(integral=False),
                                  PaperIntended(integral=False)], ids=lambda c: c.name)
def test_printed_law_ends_with_a_status_on_the_spiral(ctrl):
    r = fxtquad.simulate("spiral", ctrl)
    assert r.status.value in ("diverged", "control-non-finite")
    assert "t = " in r.message
