"""Speed changes (E17): when a change takes effect, the transition step, long schedules."""

import numpy as np
import pytest

from conftest import VARYING
from mlflc import gait, simulate
from mlflc.config import load_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

LEGACY = ["gait.switching=step_start", "gait.transition=jump"]
FIVE_SEGMENTS = (
    "gait.schedule=[{from: 0, theta_m_deg: 35, T_m: 1.0}, {from: 3, theta_m_deg: 15, T_m: 0.5}, "
    "{from: 6, theta_m_deg: 25, T_m: 0.7}, {from: 9, theta_m_deg: 10, T_m: 0.4}, {from: 12, theta_m_deg: 35, T_m: 1.0}]"
)


def perturbed(config, n, *overrides, seed=2026):
    rng = np.random.default_rng(seed)
    runs = []
    for _ in range(n):
        offset = [float(x) for x in rng.uniform(-1e-6, 1e-6, 3)]
        runs.append(simulate(load_config(config, [*overrides, f"simulation.initial_offset_deg={offset}"])))
    return runs


@pytest.fixture(scope="module")
def varying():
    return simulate(load_config(VARYING))


def test_the_rule_picks_the_touchdown_nearest_the_change():
    """On a synthetic timeline of touchdowns every 1.0 s, a change at ``from`` takes effect at the nearest one."""
    touchdowns = 0.997 * np.arange(1, 12)
    for start in np.linspace(2.2, 8.8, 67):
        schedule = np.array([[0.0, 0.6, 1.0], [start, 0.26, 0.5]])
        switched = [k for k, t in enumerate(touchdowns) if gait.segment_of_step(schedule, t, 1.0, True) == 1]
        nearest = int(np.argmin(np.abs(touchdowns - start)))
        assert switched[0] == nearest, start
        legacy = [k for k, t in enumerate(touchdowns) if gait.segment_of_step(schedule, t, 1.0, False) == 1]
        assert touchdowns[legacy[0]] >= start > touchdowns[legacy[0] - 1]


def test_the_fig13_walk_takes_four_short_steps_from_4_s(varying):
    """``from: 4.0``: short steps start at the touchdown near 4 s; four of them end inside 4–6.3 s."""
    assert varying.status == "completed"
    ends = varying.steps["time"]
    short = varying.steps["duration"] < 0.75
    assert abs(int(short.sum()) - 4) <= 1
    assert np.all((ends[short] > 4.0) & (ends[short] < 6.3))
    later = ends > 6.3
    assert later.sum() >= 3 and np.all(varying.steps["duration"][later] > 0.9)
    assert np.all(varying.steps["length"][later] > 1.0)


def test_the_legacy_rule_keeps_the_old_gait_for_a_step_begun_before_the_change():
    """``switching: step_start``: the step that starts at 3.99 s keeps T_m = 1.0 s although the change is at 4 s."""
    run = simulate(load_config(VARYING, LEGACY))
    starts = np.concatenate([[0.0], run.steps["time"][:-1]])
    k = np.flatnonzero((starts > 3.0) & (starts < 4.0))[0]
    assert run.steps["duration"][k] > 0.9


def test_every_perturbed_start_walks_with_small_errors_after_the_changes():
    """16 starts perturbed by up to 1e-6°: all walk 10 s, and the stance leg stays within 8° after the changes."""
    runs = perturbed(VARYING, 16)
    assert all(r.status == "completed" for r in runs)
    after = [np.degrees(np.abs(r.q[r.time >= 3.5, 0] - r.q_ref[r.time >= 3.5, 0])).max() for r in runs]
    assert max(after) <= 8.0, after


def test_the_jump_transition_jolts_the_stance_leg():
    """The same starts with the paper's jump (E17): the first step after a change begins far from its reference."""
    runs = perturbed(VARYING, 4, *LEGACY)
    after = [np.degrees(np.abs(r.q[r.time >= 3.5, 0] - r.q_ref[r.time >= 3.5, 0])).max() for r in runs]
    assert min(after) > 15.0, after


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_transition_step_matches_both_ends(seed):
    """A transition step starts at the given state and ends, angle and rate, where the new gait ends its steps."""
    rng = np.random.default_rng(seed)
    theta_m, period, omega = np.radians(rng.uniform(10, 35)), rng.uniform(0.4, 1.0), 3.094
    start = tuple(np.concatenate([rng.uniform(-0.6, 0.6, 3), rng.uniform(-3, 3, 3)]))
    plan = gait.blend_plan(theta_m, period, omega, start)
    begin = gait.reference_state(0.0, plan)
    np.testing.assert_allclose(begin[0::2], start[:3], atol=1e-12)
    np.testing.assert_allclose(begin[1::2], start[3:], atol=1e-12)
    nominal = gait.step_plan(theta_m, period, omega)
    end = gait.reference_state(period * (1 - 1e-12), plan)
    nominal_end = gait.reference_state(period * (1 - 1e-12), nominal)
    np.testing.assert_allclose(end, nominal_end, atol=1e-9)
    # Under the leg swap, that end is where the next (nominal) step begins.
    next_start = gait.reference_state(0.0, nominal)
    swapped = (end[4], end[5], end[2], end[3], end[0], end[1])
    np.testing.assert_allclose(swapped, next_start, atol=1e-9)
    # The rates are the derivatives of the angles, and the accelerations of the rates.
    tau = rng.uniform(0.1, 0.9) * period
    h = 1e-6
    ahead, behind = gait.reference_state(tau + h, plan), gait.reference_state(tau - h, plan)
    here = gait.reference_state(tau, plan)
    np.testing.assert_allclose((np.array(ahead[0::2]) - behind[0::2]) / (2 * h), here[1::2], atol=1e-6)
    accel = gait.reference_acceleration(tau, plan)
    np.testing.assert_allclose((np.array(ahead[1::2]) - behind[1::2]) / (2 * h), accel, atol=1e-5)


def test_the_reference_follows_the_legs_through_every_change(varying):
    """In the walk, the reference just after each transition exchange is where the legs are (no jump)."""
    run = simulate(load_config(VARYING, ["simulation.record_every=1"]))
    changes = np.flatnonzero(run.steps["transition"] == 1.0)
    assert len(changes) == 2
    for k in changes:
        i = np.searchsorted(run.time, run.steps["time"][k])  # the first sample after the exchange
        gap = run.time[i] - run.steps["time"][k]
        assert 0 < gap <= 1e-4
        after = run.steps["state_after"][k]
        # Within what the motion covers in the gap (rates of a few rad/s).
        assert np.max(np.abs(run.q_ref[i] - after[:3])) < 10 * gap
        assert np.max(np.abs(run.q_ref[i] - run.q[i])) < 20 * gap


def test_five_segments_up_and_down_walk():
    """35°/1.0 s → 15°/0.5 → 25°/0.7 → 10°/0.4 → 35°/1.0: every change takes effect near its time, all walk."""
    for run in perturbed(VARYING, 3, FIVE_SEGMENTS, "simulation.duration=15"):
        assert run.status == "completed" and run.time[-1] == pytest.approx(15.0)
        segments = run.steps["segment"].astype(int)
        changes = np.flatnonzero(np.diff(segments)) + 1
        assert list(segments[changes]) == [1, 2, 3, 4]
        np.testing.assert_allclose(run.steps["time"][changes], [3, 6, 9, 12], atol=0.5)
        # The step that starts at touchdown k has segment segments[k] and ends at touchdown k + 1;
        # after its transition step, each segment walks at its own period.
        periods = np.array([1.0, 0.5, 0.7, 0.4, 1.0])
        started = segments[:-1]
        durations = run.steps["duration"][1:]
        steady = ~np.isin(np.arange(len(started)), changes)
        np.testing.assert_allclose(durations[steady], periods[started[steady]], atol=0.06)


def test_a_fall_says_when_and_why():
    run = simulate(load_config(VARYING, ["controller.gains=[0, 0, 0]"]))
    assert run.status == "fell"
    from mlflc.simulation import run_experiment

    raw, _ = run_experiment(load_config(VARYING, ["controller.gains=[0, 0, 0]"]))
    assert raw["reason"].startswith(f"fell at t = {raw['t_end']:.4g} s: the ")
