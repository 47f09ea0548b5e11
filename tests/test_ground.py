"""The ground: a slope and uneven steps, flat between touchdown points (paper-notes E24).

Checked against the leg's own geometry at each touchdown and against the potential energy of
the walk's stored world positions, not against the kernel's bookkeeping of the ground.
"""

import dataclasses
import math

import numpy as np
import pytest

from conftest import FIG09, invoke
from mlflc import simulate
from mlflc.config import load_config
from mlflc.ensemble import member_offsets, member_variants
from mlflc.metrics import TIMING_METRICS
from mlflc.model import total_energy
from mlflc.plots import stick_figure
from mlflc.plots.stick import foothold_heights, footholds
from mlflc.simulation import ground_heights, kernel_inputs, run_kernel

pytestmark = pytest.mark.end_to_end  # simulates whole walks

SECONDS = 3.0
#: Heights of the first touchdown points, m: steps up and down of up to 1.2 cm.
HEIGHTS = [0.01, -0.005, 0.0, 0.012, 0.004, -0.008, 0.002, 0.0, 0.006, -0.003, 0.001, 0.0]


def walk(*overrides: str, seconds: float = SECONDS):
    return simulate(load_config(FIG09, [f"simulation.duration={seconds}", "simulation.record_every=1", *overrides]))


def heights_override(heights) -> str:
    return "ground.heights=[" + ", ".join(repr(h) for h in heights) + "]"


def test_heights_of_zero_give_the_bits_of_level_ground():
    # Another path through the kernel: the rises come from the list, and the run could stop at its end.
    level = walk()
    zeros = walk(heights_override([0.0] * 40))
    assert level.status == zeros.status == "completed"
    for name, series in level.series.items():
        np.testing.assert_array_equal(zeros.series[name], series, err_msg=name)
    for name, column in level.steps.items():
        np.testing.assert_array_equal(zeros.steps[name], column, err_msg=name)
    assert zeros.metrics.keys() == level.metrics.keys()
    for name, value in level.metrics.items():
        if name not in TIMING_METRICS:
            np.testing.assert_array_equal(zeros.metrics[name], value, err_msg=name)
    assert not np.any(level.steps["rise"]) and not np.any(level.series["stance_foot"][:, 1])


def test_each_touchdown_is_at_the_height_given():
    run = walk(heights_override(HEIGHTS))
    robot = run.experiment.robot
    n = len(run.steps["time"])
    assert n >= 4, run.reason if hasattr(run, "reason") else run.status
    # The leg geometry just before the exchange: the old swing leg is the new stance leg.
    after = run.steps["state_after"]
    old_stance, old_swing = after[:, 2], after[:, 0]
    swing_foot_height = robot.l1 * np.cos(old_stance) - robot.l3 * np.cos(old_swing)
    expected_rise = np.diff(np.r_[0.0, HEIGHTS])[:n]
    np.testing.assert_allclose(swing_foot_height, expected_rise, atol=1e-9)
    np.testing.assert_allclose(run.steps["rise"], expected_rise, atol=1e-15)
    # The stance foot stands on the step of the last touchdown at every sample.
    foot_y = run.series["stance_foot"][:, 1]
    step_of_sample = np.searchsorted(run.steps["time"], run.time, side="left")
    np.testing.assert_allclose(foot_y, np.r_[0.0, HEIGHTS][step_of_sample], atol=1e-15)
    # The stick diagram puts the footholds on those steps.
    np.testing.assert_allclose(foothold_heights(run), np.r_[0.0, HEIGHTS][: n + 1], atol=1e-15)
    drawn = [line.get_ydata() for ax in stick_figure(run).axes for line in ax.lines if line.get_gid() == "footholds"]
    np.testing.assert_allclose(drawn[0], np.r_[0.0, HEIGHTS][: n + 1], atol=1e-15)


def test_the_walk_stops_on_the_last_height_given():
    # A list holds the touchdowns the schedule plans; a walk that outpaces the schedule stops
    # at the last one. Here, the kernel is given fewer heights than the walk takes.
    inputs = kernel_inputs(load_config(FIG09, ["simulation.duration=3", heights_override(HEIGHTS)]))
    assert inputs.options.stop_after_touchdowns == len(HEIGHTS)
    short = dataclasses.replace(
        inputs, heights=inputs.heights[:3], options=inputs.options._replace(stop_after_touchdowns=3)
    )
    raw = run_kernel(short)
    assert raw["status"] == "completed" and raw["n_touchdowns"] == 3
    assert raw["t_end"] < 2.0 and "on the last of the ground's 3 heights" in raw["reason"]


def test_on_a_slope_the_feet_and_the_potential_follow_its_geometry():
    slope_deg = 2.0
    run = walk(f"ground.slope_deg={slope_deg}")
    robot = run.experiment.robot
    s = run.series
    tan = math.tan(math.radians(slope_deg))
    # Every foothold lies on the slope through the first.
    np.testing.assert_allclose(foothold_heights(run), tan * (footholds(run) - footholds(run)[0]), atol=1e-12)
    np.testing.assert_allclose(
        s["stance_foot"][:, 1], tan * (s["stance_foot"][:, 0] - s["stance_foot"][0, 0]), atol=1e-12
    )
    assert s["stance_foot"][-1, 1] > 0.05  # it climbed
    # Potential of the three centres of mass from the stored world positions.
    foot, hip, swing_foot, torso = s["stance_foot"], s["hip"], s["swing_foot"], s["torso_com"]
    stance_com = foot[:, 1] + (robot.l1 - robot.la1) / robot.l1 * (hip[:, 1] - foot[:, 1])
    swing_com = hip[:, 1] + robot.la3 / robot.l3 * (swing_foot[:, 1] - hip[:, 1])
    potential = robot.g * (robot.m1 * stance_com + robot.m2 * torso[:, 1] + robot.m3 * swing_com)
    plant = robot.to_array()
    for k in np.linspace(0, len(run.time) - 1, 25).astype(int):
        energy = total_energy(s["q"][k], np.zeros(3), plant, foot[k, 1])
        assert energy == pytest.approx(potential[k], rel=1e-12, abs=1e-9)


def test_drawn_terrain_repeats_with_its_seed_and_each_member_walks_its_own():
    experiment = load_config(FIG09, ["ground.terrain_std=0.005", "ground.terrain_seed=7", "ensemble.members=3"])
    heights = ground_heights(experiment)
    np.testing.assert_array_equal(
        heights, ground_heights(load_config(FIG09, ["ground.terrain_std=0.005", "ground.terrain_seed=7"]))
    )
    assert heights.size >= experiment.planned_touchdowns
    assert 0.003 < float(np.std(heights)) < 0.007
    variants = member_variants(experiment, *member_offsets(experiment))
    seeds = [dict(v.changes)["ground.terrain_seed"] for v in variants]
    assert seeds == [8, 9]
    run = walk("ground.terrain_std=0.005", "ground.terrain_seed=7")
    n = len(run.steps["time"])
    np.testing.assert_allclose(run.steps["rise"], np.diff(np.r_[0.0, heights])[:n], atol=1e-15)


@pytest.mark.parametrize(
    "override, field, expected",
    [
        (
            heights_override([0.0] * 5),
            "ground.heights",
            "5 heights, but 10 s of the schedule's steps make 20 touchdowns",
        ),
        ("ground.terrain_std=-0.01", "ground.terrain_std", "must be >= 0"),
        ("ground.slope_deg=45", "ground.slope_deg", "must be < 30"),
    ],
)
def test_bad_ground_is_refused_naming_the_field(override, field, expected):
    result = invoke("validate", FIG09, override)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert field in result.stderr and expected in result.stderr, result.stderr


def test_heights_and_a_terrain_spread_together_are_refused(tmp_path):
    config = tmp_path / "both.yaml"
    config.write_text(FIG09.read_text() + "\nground: {terrain_std: 0.01, heights: [0.0]}\n")
    result = invoke("validate", config)
    assert result.exit_code == 2, result.output
    assert "ground.heights" in result.stderr and "either heights or terrain_std" in result.stderr, result.stderr
