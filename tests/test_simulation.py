"""Closed-loop runs: the paper's claims (E9), events (E8), actuation (E5), metrics, disturbances."""

import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import reference
from conftest import ROOT, VARYING, paper_config, perturbed_offsets
from conftest import run_paper as run
from mlflc import model, simulate, simulation, sinks
from mlflc.config import load_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


@pytest.fixture(scope="module")
def varying():
    return simulate(load_config(VARYING))


def test_fig09_walks_ten_seconds_at_constant_height(fig09):
    assert fig09.status == "completed"
    assert fig09.time[-1] == pytest.approx(10.0)
    assert fig09.metrics["steps"] >= 18
    nominal_hip = 0.933 * np.cos(np.radians(30))
    np.testing.assert_allclose(fig09.steps["hip_height"], nominal_hip, atol=0.02)
    np.testing.assert_allclose(fig09.steps["duration"], 0.5, atol=0.03)


def test_fig07_tracks_worse_than_fig09(fig09):
    """Figs. 7 vs 9: poles ±3±5i give large tracking errors, ±6±5i small ones (with the 1 ms ZOH, E9)."""
    fig07 = run("fig07_large_error")
    assert fig07.metrics["rms_error_deg"][0] > 3 * fig09.metrics["rms_error_deg"][0]
    assert np.all(fig07.metrics["max_error_deg"] > fig09.metrics["max_error_deg"])


def perturbed_runs(name, n=6, seed=0):
    """Runs from the file's initial offset plus ~1e-6° noise: the switching controller chatters,
    so a claim about a design must hold for the design, not for one rounding of its trajectory."""
    base = load_config(paper_config(name)).simulation.initial_offset_deg
    return [run(name, f"simulation.initial_offset_deg={offset}") for offset in perturbed_offsets(base, n, seed)]


def test_table2_pole_minus_one_has_the_smaller_performance_index():
    """Table 2: moving the first pole from −0.2 to −1.0 lowers the PI (E6, E9)."""
    slow = [r.metrics["performance_index"] for r in perturbed_runs("table2_pole_0.2")]
    fast = [r.metrics["performance_index"] for r in perturbed_runs("table2_pole_1.0")]
    assert np.mean(fast) < np.mean(slow)
    assert np.isfinite(run("table2_pole_1.0").metrics["rise_time"]).all()


def test_impact_3kg_walks_ten_seconds(fig09):
    impact = run("fig11_impact_3kg")
    assert impact.status == "completed" and impact.time[-1] == pytest.approx(10.0)
    assert impact.metrics["steps"] >= 18
    assert impact.metrics["performance_index"] != fig09.metrics["performance_index"]


def test_paper_actuation_falls_quickly():
    """E5: with T = −G_u Γ through the paper's B the swing leg runs away within about 0.06 s."""
    r = run("fig09_small_error", "controller.actuation=paper")
    assert r.status == "fell" and r.time[-1] < 0.2


def test_zero_gains_fall_and_huge_gains_diverge():
    assert run("fig09_small_error", "controller.gains=[0,0,0]").status == "fell"
    assert run("fig09_small_error", "controller.gains=[1e308,1e308,1e308]").status == "diverged"


def test_thinning_never_changes_the_metrics():
    dense = run("fig09_small_error", "simulation.duration=1", "simulation.record_every=1")
    thin = run("fig09_small_error", "simulation.duration=1", "simulation.record_every=10")
    for name, value in dense.metrics.items():
        if name not in ("wall_time", "steps_per_second"):
            np.testing.assert_array_equal(thin.metrics[name], value)
    np.testing.assert_array_equal(thin.q[:-1], dense.q[::10][: len(thin.q) - 1])


@pytest.mark.parametrize(("duration", "record_every"), [(0.05, 1), (0.05, 7), (0.0503, 10), (0.05, 1000)])
def test_a_completed_run_stores_as_many_samples_as_its_config_says(duration, record_every):
    # t = 0, every record_every-th step and the last one: the writer sizes its chunks by this count
    result = run("fig09_small_error", f"simulation.duration={duration}", f"simulation.record_every={record_every}")
    assert result.status == "completed"
    assert len(result.time) == result.experiment.simulation.stored_samples
    assert result.time[-1] == pytest.approx(duration, abs=1e-12)


def test_metrics_agree_with_the_stored_series():
    """Recompute Eq. (4), the errors and the motor work from a record_every=1 run's series."""
    r = run("table2_pole_1.0", "simulation.record_every=1")
    dt = 1e-4
    x = np.empty((len(r.time), 6))
    x[:, 0::2] = r.q - r.q_ref
    x[:, 1::2] = r.qd - r.qd_ref
    x, torque, qd = x[1:], r.torque[1:], r.qd[1:]
    xmax, tmax = np.abs(x).max(axis=0), np.abs(torque).max(axis=0)
    pi = (x**2).sum() * dt / (xmax @ xmax) + (torque**2).sum() * dt / (tmax @ tmax)
    assert r.metrics["performance_index"] == pytest.approx(pi, rel=1e-9)
    np.testing.assert_allclose(r.metrics["max_error_deg"], np.degrees(xmax[0::2]), rtol=1e-12)
    rms = np.degrees(np.sqrt((x[:, 0::2] ** 2).sum(axis=0) * dt / r.time[-1]))
    np.testing.assert_allclose(r.metrics["rms_error_deg"], rms, rtol=1e-9)
    rel = np.column_stack([qd[:, 0], qd[:, 1] - qd[:, 0], qd[:, 1] - qd[:, 2]])
    assert r.metrics["energy"] == pytest.approx(np.abs(torque * rel).sum() * dt, rel=1e-9)
    np.testing.assert_allclose(r.metrics["peak_torque"], tmax, rtol=1e-12)
    # Rise time (E7) from the series: |error| from 90 % to 10 % of its initial value.
    err = np.abs(r.q - r.q_ref)
    for j in range(3):
        e0 = err[0, j]
        k90 = np.argmax(err[:, j] <= 0.9 * e0)
        k10 = np.argmax(err[:, j] <= 0.1 * e0)
        assert 0 < k90 < k10 and err[k10, j] <= 0.1 * e0
        lo = r.time[k10 - 1] - r.time[k90]
        hi = r.time[k10] - r.time[k90 - 1]
        assert lo <= r.metrics["rise_time"][j] <= hi


def test_world_positions_follow_the_walk(fig09):
    """Kinematics in the world frame: the stance foot advances by each step's length and stays put."""
    feet = np.unique(fig09.stance_foot[:, 0])
    np.testing.assert_allclose(np.diff(feet), fig09.steps["length"][: len(feet) - 1], rtol=1e-12)
    hip, _, _swing = model.world_points(fig09.q, fig09.stance_foot, simulation.kernel_inputs(fig09.experiment).plant)
    np.testing.assert_allclose(hip, fig09.hip)
    assert fig09.metrics["distance"] == pytest.approx(fig09.hip[-1, 0] - fig09.hip[0, 0])


def passive_touchdown_time(dt):
    """A passive swing foot falling onto the ground: a smooth event, independent of the controller."""
    exp = load_config(
        paper_config("fig09_small_error"),
        [f"simulation.dt={dt}", f"simulation.control_period={dt}", "simulation.duration=0.2"],
    )
    inputs = replace(simulation.kernel_inputs(exp), gains=np.zeros(3), y0=np.array([0.3, 0.0, -0.5, 1.0, 0.0, 2.0]))
    sink = sinks.MemorySink()
    raw = simulation.run_kernel(inputs, sink)
    assert raw["n_touchdowns"] >= 1
    return sink.steps()["time"][0]


def test_touchdown_is_located_inside_the_step():
    """E8: the crossing time converges far below dt, so it is not "the sample after"."""
    coarse, fine = passive_touchdown_time(1e-4), passive_touchdown_time(1e-5)
    assert abs(coarse - fine) < 1e-9


def test_rigid_impact_changes_the_post_touchdown_rates():
    none = run("fig09_small_error", "simulation.duration=0.6", "simulation.record_every=1")
    rigid = run("fig09_small_error", "simulation.duration=0.6", "simulation.record_every=1", "simulation.impact=rigid")
    t_event = none.steps["time"][0]
    assert rigid.steps["time"][0] == t_event
    after = np.searchsorted(none.time, t_event)
    assert not np.allclose(none.qd[after], rigid.qd[after], atol=1e-3)
    # With no impact model the rates carry over the swap (E8): swapped, they match the last sample before.
    np.testing.assert_allclose(none.qd[after, [2, 1, 0]], none.qd[after - 1], atol=0.05)


def test_torque_pulse_and_push_act_only_in_their_window():
    base = run("fig09_small_error", "simulation.duration=0.4", "simulation.record_every=1")
    for disturbance in (
        "{type: torque_pulse, joint: hip_torso, start: 0.2, duration: 0.05, torque: 80}",
        "{type: push, start: 0.2, duration: 0.05, force: 60}",
    ):
        hit = run(
            "fig09_small_error", "simulation.duration=0.4", "simulation.record_every=1", f"disturbances=[{disturbance}]"
        )
        before = hit.time < 0.2
        np.testing.assert_array_equal(hit.q[before], base.q[before])
        assert np.abs(hit.q[~before] - base.q[~before]).max() > 1e-4


def test_payload_merges_into_the_torso():
    exp = load_config(paper_config("fig09_small_error"), ["disturbances=[{type: payload, mass_kg: 10, position: 0.5}]"])
    plant = simulation.plant_with_payload(exp)
    base = exp.robot.to_array()
    m2 = base[model.P_M2] + 10
    com = (base[model.P_M2] * base[model.P_L2] + 10 * 0.5) / m2
    inertia = base[model.P_I2] + base[model.P_M2] * (base[model.P_L2] - com) ** 2 + 10 * (0.5 - com) ** 2
    np.testing.assert_allclose(plant[[model.P_M2, model.P_L2, model.P_I2]], [m2, com, inertia])
    # The merged body has the same mass matrix as the two bodies it replaces (parallel axes).
    q = np.array([0.2, -0.1, 0.3])
    mass, _ = reference.mass_matrix_and_bias(q, np.zeros(3), plant)
    mass_base, _ = reference.mass_matrix_and_bias(q, np.zeros(3), base)
    hip_jac = np.array([0.933 * np.cos(q[0]), 0, 0]), np.array([-0.933 * np.sin(q[0]), 0, 0])
    # Point mass at 0.5 m on the torso: its Jacobian columns for θ1 (hip) and θ2 (along the torso).
    jx = hip_jac[0] + np.array([0, 0.5 * np.cos(q[1]), 0])
    jy = hip_jac[1] + np.array([0, -0.5 * np.sin(q[1]), 0])
    np.testing.assert_allclose(mass, mass_base + 10 * (np.outer(jx, jx) + np.outer(jy, jy)), rtol=1e-12)


def test_explicit_scaling_factors_override_the_poles(fig09):
    """An explicit 3 × 6 matrix in the config is the design; the same matrix as Fig. 9's poles walks the same."""
    from mlflc import design

    matrix = design.scaling_factors(design.PAPER_DESIGNS["fig09_small_error"]).tolist()
    exp = load_config(
        paper_config("fig09_small_error"), ["controller.poles=null", f"controller.scaling_factors={matrix}"]
    )
    r = simulate(exp)
    np.testing.assert_array_equal(r.q, fig09.q)
    assert np.isnan(r.design["char_poly"]).all() and np.isnan(r.design["poles_re"]).all()
    other = simulate(
        load_config(
            paper_config("fig09_small_error"),
            [
                "controller.poles=null",
                f"controller.scaling_factors={(np.array(matrix) * 0.5).tolist()}",
                "simulation.duration=1",
            ],
        )
    )
    assert not np.array_equal(other.q, fig09.q[: len(other.q)])


def test_omega_from_the_model_and_fall_height_are_used():
    from mlflc import gait

    exp = load_config(paper_config("fig09_small_error"), ["gait.omega=model"])
    assert simulation.kernel_inputs(exp).omega == pytest.approx(gait.stance_frequency(exp.robot.to_array()))
    assert simulate(exp).status == "completed"
    # The nominal hip is at 0.81 m: a fall height above that ends the run at once.
    low = run("fig09_small_error", "simulation.fall_hip_height=0.85")
    assert low.status == "fell" and low.time[-1] < 0.01


@pytest.mark.parametrize("seconds", [0.0137, 1e9])
def test_segments_do_not_change_a_run(monkeypatch, seconds):
    """A run cut into kernel calls of any length is the same run, bit for bit."""
    config = ["simulation.duration=2.5", "disturbances=[{type: push, start: 1.0, duration: 0.05, force: 40}]"]
    reference_run = run("fig09_small_error", *config)
    monkeypatch.setattr(simulation, "SEGMENT_SECONDS", seconds)
    cut = run("fig09_small_error", *config)
    for name in ("time", "q", "qd", "q_ref", "qd_ref", "torque", "surface", "stance_foot", "hip"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(reference_run, name), err_msg=name)
    for name, value in reference_run.steps.items():
        np.testing.assert_array_equal(cut.steps[name], value, err_msg=name)
    for name, value in reference_run.metrics.items():
        if name not in ("wall_time", "steps_per_second"):
            np.testing.assert_array_equal(cut.metrics[name], value, err_msg=name)


def test_a_run_can_stop_just_after_a_touchdown(fig09):
    """``stop_after_touchdowns``: the run ends at that exchange, with the state the steps record gives."""
    inputs = simulation.kernel_inputs(fig09.experiment)
    inputs = replace(inputs, options=inputs.options._replace(stop_after_touchdowns=2))
    sink = sinks.MemorySink(series=False)
    raw = simulation.run_kernel(inputs, sink)
    steps = sink.steps()
    assert raw["n_touchdowns"] == 2 and raw["status"] == "completed"
    assert raw["t_end"] == steps["time"][1] == fig09.steps["time"][1]
    for name, value in steps.items():
        np.testing.assert_array_equal(value, fig09.steps[name][:2], err_msg=name)
    # The state after an exchange is the swapped pre-exchange posture: the new stance leg is the old swing leg.
    after = steps["state_after"][0]
    assert after[0] == pytest.approx(-fig09.steps["stance_angle"][0] * 1.0, abs=0.05)


def test_growing_rows_equal_the_concatenated_chunks():
    """Chunks of every size, across several doublings, come back as np.concatenate gives them."""
    rng = np.random.default_rng(3)
    sizes = [1, 5, 63, 1, 200, 7, 0, 1000, 3]
    chunks = [{"t": rng.normal(size=n), "q": rng.normal(size=(n, 3)), "k": rng.integers(0, 9, n)} for n in sizes]
    rows = sinks.GrowingRows({"t": 0, "q": 3, "k": 0})
    assert rows.arrays()["q"].shape == (0, 3)
    for chunk in chunks:
        rows.append(chunk)
    got = rows.arrays()
    for name in ("t", "q", "k"):
        expected = np.concatenate([c[name] for c in chunks])
        np.testing.assert_array_equal(got[name], expected)
        assert got[name].dtype == expected.dtype
    chunks[0]["t"][0] = 99.0  # the rows are copies, not views of the chunks
    assert got["t"][0] != 99.0 and rows.arrays()["t"][0] != 99.0


#: Everything that calls compiled code from Python, run in a fresh process: prints the functions
#: numba had to compile there (a listener on its compile event, which a cache hit does not fire).
CALLS_FROM_PYTHON = r"""
import json, sys
from numba.core import event

compiled = []


class Compiles(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)

    def on_end(self, ev):
        pass


event.register("numba:compile", Compiles())

import numpy as np
import mlflc
from mlflc import fuzzy, gait, simulation

for path in sys.argv[1:]:
    experiment = mlflc.load_config(path, ["simulation.duration=0.05"])
    mlflc.simulate(experiment)  # the kernel, its inputs, the bodies' world points
    simulation.run_kernel(simulation.kernel_inputs(experiment))  # as sweeps and ensembles run it
    simulation.lemma3_at(experiment)
e = np.linspace(-1.5, 1.5, 5)
fuzzy.fsc(e, e[::-1])
fuzzy.cascade(np.zeros((2, 6)))
fuzzy.mlflc(np.zeros((2, 6)), np.ones((3, 6)), [1.0, 1.0, 1.0])
gait.reference([0.0, 0.1], 0.5, 1.0)
print(json.dumps(compiled))
"""


def test_a_second_process_compiles_nothing_that_python_calls(tmp_path):
    """Every compiled function that Python calls is an entry point, cached on disk (``jit(entry=True)``).

    Otherwise each process would compile it anew, a second or more before it can start. The
    first process fills the cache (in a fresh clone it compiles); the second must only load it.
    """
    script = tmp_path / "calls.py"
    script.write_text(CALLS_FROM_PYTHON)
    # Ideal and real motors, a speed change, a touchdown force: every argument type the kernel gets.
    configs = [*sorted((ROOT / "configs").glob("*.yaml")), ROOT / "configs" / "paper" / "fig11_impact_3kg.yaml"]
    env = {key: value for key, value in os.environ.items() if key != "MLFLC_FASTMATH"}
    for _ in range(2):
        done = subprocess.run([sys.executable, script, *configs], env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1]) == []
