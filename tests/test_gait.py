"""Reference gait, Eqs. (5)–(7) with E3: boundary conditions, continuity, the printed P3's error."""

import numpy as np
import pytest

from mlflc import gait
from mlflc.config import RobotParameters

CASES = [(np.radians(30), 0.5, 3.094), (np.radians(35), 1.0, 3.094), (np.radians(15), 0.5, 3.0)]


@pytest.mark.parametrize("theta_m, period, omega", CASES)
def test_boundary_conditions(theta_m, period, omega):
    q0, qd0 = gait.reference(0.0, theta_m, period, omega)
    # Just before the end: past T_m the reference holds its end position.
    q1, qd1 = gait.reference(period * (1 - 1e-12), theta_m, period, omega)
    np.testing.assert_allclose(q0[0], [-theta_m, 0, theta_m], atol=1e-12)
    np.testing.assert_allclose(q1[0], [theta_m, 0, -theta_m], atol=1e-9)
    # Velocity continuity under the swap θ1 ↔ θ3 (E3).
    np.testing.assert_allclose(qd0[0, 2], qd1[0, 0], rtol=1e-9)
    np.testing.assert_allclose(qd1[0, 2], qd0[0, 0], rtol=1e-9)
    np.testing.assert_allclose(qd0[0, 0], omega * theta_m / np.tanh(omega * period / 2), rtol=1e-12)


@pytest.mark.parametrize("theta_m, period, omega", CASES)
def test_support_exchange_is_continuous(theta_m, period, omega):
    end_q, end_qd = gait.reference(period * (1 - 1e-12), theta_m, period, omega)
    start_q, start_qd = gait.reference(0.0, theta_m, period, omega)
    swap = [2, 1, 0]
    np.testing.assert_allclose(end_q[0, swap], start_q[0], atol=1e-9)
    np.testing.assert_allclose(end_qd[0, swap], start_qd[0], rtol=1e-8, atol=1e-9)


def test_rates_are_derivatives_of_angles():
    t = np.linspace(0.01, 0.49, 50)
    h = 1e-6
    q_plus, _ = gait.reference(t + h, np.radians(30), 0.5)
    q_minus, _ = gait.reference(t - h, np.radians(30), 0.5)
    _, qd = gait.reference(t, np.radians(30), 0.5)
    np.testing.assert_allclose((q_plus - q_minus) / (2 * h), qd, atol=1e-6)


def test_holds_end_position_after_the_period():
    q, qd = gait.reference([0.6, 1.0], np.radians(30), 0.5)
    np.testing.assert_allclose(q, [[np.radians(30), 0, -np.radians(30)]] * 2)
    np.testing.assert_allclose(qd, 0.0)


def test_printed_p3_misses_the_end_point():
    """E3: with the printed "3P0" in P3 the swing leg does not reach −θm at T_m."""
    theta_m, period, omega = np.radians(30), 0.5, 3.094
    coeff = gait.step_plan(theta_m, period, omega)
    p0, p1, c2 = theta_m, coeff[5], coeff[4]
    p2 = -(3 * theta_m + omega * c2 * period + 2 * p1 * period + 3 * p0) / period**2
    p3_printed = (omega * c2 * period + 2 * theta_m + p1 * period + 3 * p0) / period**3
    p3_corrected = (omega * c2 * period + 2 * theta_m + p1 * period + 2 * p0) / period**3
    end = lambda p3: p0 + p1 * period + p2 * period**2 + p3 * period**3  # noqa: E731
    assert abs(end(p3_corrected) + theta_m) < 1e-12
    assert abs(end(p3_printed) + theta_m) > 0.1


def test_midstance_puts_both_legs_vertical():
    """E8: at T_m/2 the nominal gait has θ1* = θ3* = 0 (the swing foot at ground level)."""
    q, _ = gait.reference(0.25, np.radians(30), 0.5)
    np.testing.assert_allclose(q[0], 0.0, atol=1e-12)


def test_model_frequency_is_close_to_the_papers_constant():
    """E2: 3.0934 at g = 9.8 and 3.0950 at g = 9.81 for the default parameters."""
    assert gait.stance_frequency(RobotParameters(g=9.8).to_array()) == pytest.approx(3.0934, abs=5e-5)
    assert gait.stance_frequency(RobotParameters().to_array()) == pytest.approx(3.0950, abs=5e-5)


def test_schedule_segment_lookup():
    schedule = np.array([[0.0, 0.6, 1.0], [4.0, 0.26, 0.5], [6.0, 0.6, 1.0]])
    assert [gait.segment_at(schedule, t) for t in (0.0, 3.99, 4.0, 5.5, 6.0, 9.0)] == [0, 0, 1, 1, 2, 2]


@pytest.mark.parametrize(("theta_deg", "period"), [(30, 0.5), (20, 0.4), (35, 0.7)])
def test_a_walk_starts_where_the_reference_does(theta_deg, period):
    # Computed by Python (so that a run needs no compiled code); the compiled functions round their
    # own way, by an ulp or so.
    theta_m, omega = np.radians(theta_deg), 3.094
    plan, y_ref = gait.start_of_walk(theta_m, period, omega)
    np.testing.assert_allclose(plan, gait.step_plan(theta_m, period, omega), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(y_ref, gait.reference_state(0.0, plan), rtol=1e-14, atol=1e-15)
    # The start is the reference's: the stance leg at −θm, the swing leg at +θm, the torso upright.
    np.testing.assert_allclose(y_ref[0::2], [-theta_m, 0.0, theta_m], atol=1e-15)
