"""The compiled kernel's pieces against the plain-NumPy reference (to 1e-10) and virtual work."""

import numpy as np
import pytest

import reference
from mlflc import control, design, fuzzy, gait, integration, model
from mlflc.config import RobotParameters

PLANT = RobotParameters().to_array()
DYNAMICS = model.dynamics_constants(PLANT)
LENGTHS = (PLANT[model.P_L1], PLANT[model.P_L3])
NO_DISTURBANCES = (np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)))


def kernel_rk4(y, h, force, t=0.0, last_touchdown=-1.0, disturbances=NO_DISTURBANCES):
    """One step of the kernel's RK4, as the kernel calls it (its angles' sines and cosines given)."""
    sincos = model.angle_sincos(y[0], y[1], y[2])
    return np.array(
        integration.rk4_step(t, tuple(y), sincos, h, (tuple(force), DYNAMICS, LENGTHS, last_touchdown, disturbances))
    )


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-1, 1, (n, 3)), rng.uniform(-4, 4, (n, 3))]), rng


def test_derivative_agrees_with_reference():
    states, rng = random_states(300, 10)
    for y in states:
        force = rng.uniform(-2000, 2000, 3)
        expected = reference.derivative(y, force, PLANT)
        got = model.accelerations(*y, *force, PLANT)
        np.testing.assert_allclose(got, expected[3:], rtol=1e-10, atol=1e-10 * np.abs(expected[3:]).max())


def reference_rk4(y, h, force):
    k1 = reference.derivative(y, force, PLANT)
    k2 = reference.derivative(y + h / 2 * k1, force, PLANT)
    k3 = reference.derivative(y + h / 2 * k2, force, PLANT)
    k4 = reference.derivative(y + h * k3, force, PLANT)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_rk4_step_agrees_with_reference():
    states, rng = random_states(50, 11)
    for y in states:
        force = rng.uniform(-1000, 1000, 3)
        np.testing.assert_allclose(kernel_rk4(y, 1e-4, force), reference_rk4(y, 1e-4, force), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("design_name", ["fig09_small_error", "table2_pole_0.2"])
@pytest.mark.parametrize("decoupled", [True, False])
def test_controller_update_agrees_with_full_inference(design_name, decoupled):
    scaling = design.scaling_factors(design.PAPER_DESIGNS[design_name])
    gains = np.array([1500.0, 1000.0, 1500.0])
    levels = fuzzy.output_levels(7)
    table = fuzzy.rule_table(levels)
    theta_m, period, omega = np.radians(30), 0.5, 3.094
    plan = gait.step_plan(theta_m, period, omega)
    rng = np.random.default_rng(12)
    unsaturated = 0
    for _ in range(200):
        tau = rng.uniform(0, 0.6)
        d = reference.desired_state(tau, theta_m, period, omega)
        # Small errors, so that the FSCs work inside their boundary layers as well as saturated.
        scale = 10.0 ** rng.uniform(-5, -1)
        y = np.array([d[0], d[2], d[4], d[1], d[3], d[5]]) + scale * rng.normal(size=6)
        u, surface, _ = control.control_update(tau, tuple(y), plan, scaling, gains, table)
        torque = control.motor_command(u, decoupled, (np.inf, np.inf, np.inf))
        force = control.ideal_forces(u, decoupled)
        np.testing.assert_allclose(force, control.motor_forces(torque), rtol=1e-12, atol=1e-9)
        u = np.array(u)
        t_ref, f_ref, s_ref = reference.controller_update(
            tau, y, theta_m, period, omega, scaling, gains, levels, decoupled
        )
        np.testing.assert_allclose(torque, t_ref, rtol=1e-10, atol=1e-10 * 1500)
        np.testing.assert_allclose(force, f_ref, rtol=1e-10, atol=1e-10 * 1500)
        np.testing.assert_allclose(surface, s_ref, rtol=1e-10, atol=1e-12)
        unsaturated += np.any(np.abs(u) < 0.99 * gains)
    assert unsaturated > 20  # the comparison covered the boundary layer, not only saturation


def virtual_work_forces(point, q, force, h=1e-7):
    """Generalized forces Jᵀ F of a force at a point, J by central differences."""
    jac = np.zeros((2, 3))
    for i in range(3):
        dq = np.zeros(3)
        dq[i] = h
        jac[:, i] = (np.array(point(q + dq)) - np.array(point(q - dq))) / (2 * h)
    return jac.T @ force


def disturbance_forces(t, q, last_touchdown, touchdown=None, pulses=None, pushes=None):
    empty3, empty4 = np.zeros((0, 3)), np.zeros((0, 4))
    disturbances = (
        empty3 if touchdown is None else touchdown,
        empty4 if pulses is None else pulses,
        empty3 if pushes is None else pushes,
    )
    return integration.add_disturbance_forces(
        (0.0, 0.0, 0.0), t, model.angle_sincos(*q), LENGTHS, last_touchdown, disturbances
    )


def test_disturbance_forces_are_virtual_work():
    rng = np.random.default_rng(13)
    swing = lambda q: model.swing_foot_position(q[0], q[2], PLANT)  # noqa: E731
    hip = lambda q: model.hip_position(q[0], PLANT)  # noqa: E731
    for _ in range(20):
        q = rng.uniform(-0.8, 0.8, 3)
        fx, fy = rng.uniform(-50, 50, 2)
        td = np.array([[fx, fy, 0.1]])
        got = disturbance_forces(1.05, q, 1.0, touchdown=td)
        np.testing.assert_allclose(got, virtual_work_forces(swing, q, np.array([fx, fy])), rtol=1e-6, atol=1e-6)
        # Outside its window the touchdown force is off.
        assert disturbance_forces(1.2, q, 1.0, touchdown=td) == (0, 0, 0)
        push = np.array([[1.0, 0.1, fx]])
        got = disturbance_forces(1.05, q, -1.0, pushes=push)
        np.testing.assert_allclose(got, virtual_work_forces(hip, q, np.array([fx, 0.0])), rtol=1e-6, atol=1e-6)
        # A train of pushes (random pushes are pushes): the one acting among others, none between them.
        train = np.array([[0.3, 0.1, 9.0], [1.0, 0.1, fx], [1.7, 0.1, -4.0], [2.9, 0.1, 2.0]])
        got = disturbance_forces(1.05, q, -1.0, pushes=train)
        np.testing.assert_allclose(got, virtual_work_forces(hip, q, np.array([fx, 0.0])), rtol=1e-6, atol=1e-6)
        assert disturbance_forces(1.2, q, -1.0, pushes=train) == (0, 0, 0)
        assert disturbance_forces(0.2, q, -1.0, pushes=train) == (0, 0, 0)
    for joint in range(3):
        pulse = np.array([[joint, 0.0, 1.0, 7.0]])
        got = disturbance_forces(0.5, np.array([0.1, 0.0, -0.1]), -1.0, pulses=pulse)
        np.testing.assert_allclose(got, model.INPUT_MATRIX[:, joint] * 7.0)


def test_input_matrix_inverse():
    np.testing.assert_array_equal(model.INPUT_MATRIX @ model.INPUT_MATRIX_INVERSE, np.eye(3))


def test_the_unrolled_cascade_is_the_general_one():
    """The kernel's six-input Γ (``gamma_six``) against the layered cascade of Fig. 4 (to rounding: fast-math)."""
    rng = np.random.default_rng(14)
    table = fuzzy.rule_table(fuzzy.output_levels(7))
    work = np.empty(6)
    for z in rng.uniform(-1.3, 1.3, (300, 6)) * 10.0 ** rng.uniform(-3, 0, (300, 1)):
        assert fuzzy.gamma_six(*z, table) == pytest.approx(fuzzy.cascade_scalar(z, table, work), abs=1e-15)


def test_the_small_linear_solver_agrees_with_lapack():
    """``model.solve_linear`` (used by the impact map) against numpy.linalg.solve, pivoting included."""
    rng = np.random.default_rng(15)
    for n in (1, 3, 7):
        for _ in range(50):
            a = rng.normal(size=(n, n))
            a[0, 0] = 1e-14  # forces a row exchange
            b = rng.normal(size=n)
            np.testing.assert_allclose(model.solve_linear(a, b), np.linalg.solve(a, b), rtol=1e-9, atol=1e-12)
    assert np.isnan(model.solve_linear(np.zeros((2, 2)), np.ones(2))).all()
