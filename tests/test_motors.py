"""Motors and sensors (E21): torque limits, lag, delay, noise and quantization, each checked."""

import numpy as np
import pytest

from conftest import run_paper
from mlflc import control, kernel

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

SHORT = "simulation.duration=1.5"


@pytest.fixture(scope="module")
def ideal():
    return run_paper("fig09_small_error", SHORT)


def test_torque_limits_are_respected_to_rounding():
    limits = [600.0, 900.0, 700.0]
    run = run_paper("fig09_small_error", SHORT, f"robot.motors.torque_limit={limits}")
    assert np.all(np.abs(run.torque) <= np.array(limits) * (1 + 1e-12))
    assert np.all(run.metrics["peak_torque"] <= np.array(limits) * (1 + 1e-12))
    # Decoupled actuation asks more than that of the ankle: it sits at its limit a good part of the time.
    assert run.metrics["time_at_limit"][0] > 0.2
    # One number limits every motor.
    single = run_paper("fig09_small_error", SHORT, "robot.motors.torque_limit=800")
    assert np.abs(single.torque).max() <= 800 * (1 + 1e-12)


def test_the_motor_lag_is_first_order():
    """A held target: the applied torque approaches it as 1 − e^(−t/τ)."""
    dt, tau = 1e-4, 0.01
    factor = -np.expm1(-dt / tau)
    applied = (0.0, 0.0, 0.0)
    for _ in range(200):
        applied = control.driven(applied, (100.0, -50.0, 10.0), factor)
    np.testing.assert_allclose(applied, np.array([100.0, -50.0, 10.0]) * -np.expm1(-200 * dt / tau), rtol=1e-9)
    assert control.driven((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), 1.0) == (4.0, 5.0, 6.0)


def test_the_delay_line_applies_each_command_d_updates_later():
    line = np.zeros((3, 3))
    head = 0
    targets = []
    for n in range(8):
        target, head = kernel.through_delay_line((float(n), 0.0, 0.0), line, head)
        targets.append(target[0])
    assert targets == [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize(
    "setting",
    [
        "robot.sensors.angle_noise_deg=0.01",
        "robot.sensors.rate_noise_deg_s=0.5",
        "robot.sensors.angle_resolution_deg=0.01",
        "robot.sensors.rate_resolution_deg_s=0.5",
        "robot.motors.delay_periods=2",
        "robot.motors.time_constant=0.002",
    ],
)
def test_each_imperfection_changes_a_run_and_is_reproducible(ideal, setting):
    first = run_paper("fig09_small_error", SHORT, setting)
    again = run_paper("fig09_small_error", SHORT, setting)
    assert not np.array_equal(first.q, ideal.q)
    np.testing.assert_array_equal(first.q, again.q)
    np.testing.assert_array_equal(first.torque, again.torque)


@pytest.mark.parametrize("setting", ["robot.sensors.angle_noise_deg=0.01", "robot.sensors.rate_noise_deg_s=0.5"])
def test_the_noise_follows_its_seed(setting):
    one = run_paper("fig09_small_error", SHORT, setting, "robot.sensors.seed=1")
    two = run_paper("fig09_small_error", SHORT, setting, "robot.sensors.seed=2")
    assert not np.array_equal(one.q, two.q)


def test_the_noise_generator_is_standard_normal():
    rng = np.array([12345], dtype=np.uint64)
    samples = np.array([control.normal_pair(rng) for _ in range(20000)]).ravel()
    assert abs(samples.mean()) < 0.02 and abs(samples.std() - 1.0) < 0.02
    assert abs(np.mean(samples**4) - 3.0) < 0.15  # Gaussian kurtosis


def test_quantization_rounds_to_the_resolution():
    assert control.quantized(0.0123, 0.01) == pytest.approx(0.01)
    assert control.quantized(-0.0151, 0.01) == pytest.approx(-0.02)
    assert control.quantized(0.123456, 0.0) == 0.123456


def test_the_paper_design_needs_strong_motors():
    """Where the Fig. 9 design stops walking as one limit for all motors tightens (E21)."""
    assert run_paper("fig09_small_error", "robot.motors.torque_limit=500", record=False).status == "completed"
    assert run_paper("fig09_small_error", "robot.motors.torque_limit=200", record=False).status == "fell"


def test_the_stored_command_is_what_the_lagged_motors_are_driven_towards(ideal):
    """``torque_target`` is the command after the limit and the delay; the applied ``torque`` follows it
    through the first-order lag, one integration step after another, while the command is held."""
    np.testing.assert_array_equal(ideal.torque_target, ideal.torque)  # ideal motors apply the command
    limits = np.array([180.0, 250.0, 250.0])
    dt, tau = 1e-4, 0.01
    run = run_paper(
        "fig09_small_error",
        "simulation.duration=0.3",
        "simulation.record_every=1",
        f"robot.motors.torque_limit={limits.tolist()}",
        f"robot.motors.time_constant={tau}",
    )
    command, applied = run.torque_target, run.torque
    assert np.all(np.abs(command) <= limits * (1 + 1e-12)) and np.abs(command).max(axis=0).tolist() == limits.tolist()
    held = np.all(command[1:] == command[:-1], axis=1)
    assert held.mean() > 0.8, "the command changes at the control updates only"
    factor = -np.expm1(-dt / tau)
    expected = applied[:-1] + factor * (command[:-1] - applied[:-1])
    np.testing.assert_allclose(applied[1:][held], expected[held], rtol=0, atol=1e-9 * limits.max())
    assert np.abs(applied - command).max() > 10.0, "the lag makes the applied torque trail the command"
