"""Lemma 3 (E18) along runs, the absolute index (E13) and what a design places (E19).

The Lemma 3 quantities are checked against an independent computation at random states: the
mass matrix and bias forces of the NumPy reference (``benchmarks/reference.py``, written from the
Lagrangian, not the kernel's code), G = [0; M⁻¹] or [0; M⁻¹B] built row by row, Ẏ_d by central
differences of the reference gait, and ``numpy.linalg.eigvalsh`` of the symmetric part.
"""

import json

import h5py
import numpy as np
import pytest

import reference
from conftest import FIG09, invoke, paper_config, perturbed_offsets, run_paper
from mlflc import design, model, paper, simulation
from mlflc.config import load_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


def independent_lemma3(experiment, y, tau):
    inputs = simulation.kernel_inputs(experiment)
    plant, scaling, gains = inputs.plant, inputs.scaling, inputs.gains
    q, qd = np.asarray(y[:3]), np.asarray(y[3:])
    mass, bias = reference.mass_matrix_and_bias(q, qd, plant)
    inverse = np.linalg.inv(mass)
    inputs_to_accel = inverse if experiment.controller.actuation == "decoupled" else inverse @ model.INPUT_MATRIX
    g_matrix = np.zeros((6, 3))
    g_matrix[1::2] = inputs_to_accel
    drift = np.zeros(6)
    drift[0::2] = qd
    drift[1::2] = inverse @ (-bias)
    theta_m, period = inputs.schedule[0, 1], inputs.schedule[0, 2]
    h = 1e-6
    d_ref = (
        reference.desired_state(tau + h, theta_m, period, inputs.omega)
        - reference.desired_state(tau - h, theta_m, period, inputs.omega)
    ) / (2 * h)
    a = scaling @ g_matrix
    g_lower = np.linalg.eigvalsh(0.5 * (a + a.T)).min()
    f = np.abs(scaling @ (drift - d_ref))
    needed = f / g_lower if g_lower > 0 else np.full(3, np.inf)
    return g_lower, f, needed, gains - needed


@pytest.mark.parametrize("actuation", ["decoupled", "paper"])
def test_lemma3_terms_agree_with_an_independent_computation(actuation):
    experiment = load_config(FIG09, [f"controller.actuation={actuation}"])
    rng = np.random.default_rng(31)
    for _ in range(25):
        y = np.concatenate([rng.uniform(-0.6, 0.6, 3), rng.uniform(-3, 3, 3)])
        tau = rng.uniform(0.05, 0.45)
        got = simulation.lemma3_at(experiment, y, tau)
        g_lower, drift, needed, margin = independent_lemma3(experiment, y, tau)
        assert got["g_lower"] == pytest.approx(g_lower, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(got["drift"], drift, rtol=1e-6, atol=1e-6)
        if g_lower > 0:
            np.testing.assert_allclose(got["needed_gain"], needed, rtol=1e-6)
            np.testing.assert_allclose(got["margin"], margin, rtol=1e-6, atol=1e-6)
        else:
            assert np.all(np.isinf(got["needed_gain"]))


def test_the_smallest_eigenvalue_of_symmetric_3x3_matrices():
    from mlflc.lemma3 import smallest_symmetric_eigenvalue

    rng = np.random.default_rng(32)
    for _ in range(200):
        a = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-3, 3)
        s = 0.5 * (a + a.T)
        got = smallest_symmetric_eigenvalue(s[0, 0], s[0, 1], s[0, 2], s[1, 1], s[1, 2], s[2, 2])
        assert got == pytest.approx(np.linalg.eigvalsh(s).min(), rel=1e-9, abs=1e-12 * np.abs(s).max())
    assert smallest_symmetric_eigenvalue(3.0, 0.0, 0.0, 1.0, 0.0, 2.0) == 1.0


def test_the_stability_series_and_metrics_match_along_a_run(fig09):
    """The stored margin is G_u − needed gain; the metrics summarize the control-rate values."""
    s = fig09.stability
    np.testing.assert_allclose(s["margin"], fig09.design["gains"] - s["needed_gain"], rtol=1e-12)
    holds = np.mean(s["margin"][1:] > 0, axis=0)  # samples are at the control rate (record_every = control_every)
    np.testing.assert_allclose(holds, fig09.metrics["lemma3_holds"], atol=0.01)
    assert np.all(fig09.metrics["lemma3_min_margin"] <= s["margin"].min(axis=0) + 1e-9)
    p95 = np.percentile(s["needed_gain"][1:], 95, axis=0)
    np.testing.assert_allclose(fig09.metrics["lemma3_needed_gain_p95"], p95, rtol=0.03)
    # E18: with decoupled actuation the swing surface needs about 2,700 N·m at the 95th percentile.
    assert 2200 < fig09.metrics["lemma3_needed_gain_p95"][2] < 3200
    assert fig09.metrics["lemma3_holds"][2] < 0.8 and fig09.metrics["lemma3_g_lower_min"] > 0


def test_with_the_printed_actuation_no_gain_satisfies_lemma3():
    """E5/E18: with T through B as printed, g_ℓ is negative at every sample."""
    run = run_paper("fig09_small_error", "controller.actuation=paper", "simulation.record_every=1")
    assert np.all(run.stability["g_lower"] < 0)
    assert np.all(run.metrics["lemma3_holds"] == 0) and run.metrics["lemma3_g_lower_min"] < 0


def test_every_run_file_has_the_stability_group_and_check_reports_it(tmp_path):
    result = invoke("run", FIG09, "simulation.duration=0.3", "--out", tmp_path, "--json")
    run_dir = json.loads(result.stdout)["run_dir"]
    with h5py.File(f"{run_dir}/result.h5") as f:
        for name in ("g_lower", "drift", "needed_gain", "margin", "in_boundary_layer"):
            assert f["stability"][name].shape[0] == f["time"].shape[0]
            assert f["stability"][name].dims[0][0] == f["time"]
        metrics = {k: f["metrics"][k][()] for k in ("lemma3_holds", "lemma3_needed_gain_p95", "boundary_layer")}
    check = invoke("check", run_dir, "--json")
    assert check.exit_code == 0, check.output
    summary = json.loads(check.stdout)
    assert [s["holds_fraction"] for s in summary["surfaces"]] == pytest.approx(list(metrics["lemma3_holds"]))
    assert [s["needed_gain_p95"] for s in summary["surfaces"]] == pytest.approx(list(metrics["lemma3_needed_gain_p95"]))
    text = invoke("check", run_dir)
    assert text.exit_code == 0 and "S3 (swing)" in text.stdout and "λ_min" in text.stdout
    assert invoke("check", tmp_path / "nothing").exit_code == 2


def test_the_absolute_index_separates_fig7_from_fig9_in_every_start():
    """E13: the paper's index cannot tell the designs apart; the absolute index always can."""
    for offset in perturbed_offsets([0.0, 0.0, 0.0], 16, seed=5):
        fig07 = run_paper("fig07_large_error", f"simulation.initial_offset_deg={offset}", record=False)
        fig09 = run_paper("fig09_small_error", f"simulation.initial_offset_deg={offset}", record=False)
        assert fig07.metrics["absolute_index"] > 2 * fig09.metrics["absolute_index"]
        assert fig07.metrics["absolute_index_angle"] > 10 * fig09.metrics["absolute_index_angle"]
        assert np.isfinite(fig07.metrics["performance_index"]) and np.isfinite(fig09.metrics["performance_index"])


def test_the_absolute_index_is_its_definition(fig09):
    """(1/t) ∫ [Σ(e/1°)² + Σ(ė/10°/s)² + Σ(T/G_u)²] dt, recomputed from a record_every = 1 run."""
    run = run_paper("fig09_small_error", "simulation.duration=1", "simulation.record_every=1")
    dt, t = 1e-4, run.time[-1]
    e = np.degrees(run.q - run.q_ref)[1:]
    ed = np.degrees(run.qd - run.qd_ref)[1:]
    torque = run.torque[1:]
    angle = (e**2).sum() * dt / t
    rate = (ed**2 / 100.0).sum() * dt / t
    effort = ((torque / run.design["gains"]) ** 2).sum() * dt / t
    assert run.metrics["absolute_index_angle"] == pytest.approx(angle, rel=1e-9)
    assert run.metrics["absolute_index_rate"] == pytest.approx(rate, rel=1e-9)
    assert run.metrics["absolute_index_torque"] == pytest.approx(effort, rel=1e-9)
    assert run.metrics["absolute_index"] == pytest.approx(angle + rate + effort, rel=1e-12)
    weight = (12.2 + 49.0 + 12.2) * 9.81
    assert run.metrics["cost_of_transport"] == pytest.approx(run.metrics["energy"] / (weight * run.metrics["distance"]))


@pytest.mark.parametrize("name", sorted(paper.DESIGNS))
def test_the_papers_designs_reduce_to_one_shared_rate(name):
    """E19: on the manifold every joint decays at the real pole's rate, whatever the complex pairs."""
    analysis = design.sliding_motion(design.scaling_factors(paper.DESIGNS[name]))
    real_pole = -paper.DESIGNS[name][0].real if isinstance(paper.DESIGNS[name][0], complex) else -paper.DESIGNS[name][0]
    assert analysis["shared_rate"] == pytest.approx(real_pole, rel=2e-3)
    np.testing.assert_allclose(analysis["joint_rates"], real_pole, rtol=2e-3)
    result = invoke("design", "--poles", ",".join(design.format_pole(p) for p in paper.DESIGNS[name]))
    assert result.exit_code == 0
    assert "decay rate of each joint" in result.stdout and "one shared rate per joint" in result.stderr


def test_a_design_of_distinct_real_poles_has_no_shared_rate():
    analysis = design.sliding_motion(design.scaling_factors([-1, -2, -3, -4, -5]))
    assert analysis["shared_rate"] is None and analysis["coupling"] > 0.1
    # Λ = −C_r⁻¹ C_e: the sliding matrix of the definition.
    s = design.scaling_factors([-1, -2, -3, -4, -5])
    np.testing.assert_allclose(analysis["sliding_matrix"], -np.linalg.solve(s[:, 1::2], s[:, 0::2]))
    result = invoke("design", "--poles", "-1,-2,-3,-4,-5")
    assert "shared rate" not in result.stderr


def test_design_with_a_config_gives_the_gains_lemma3_needs_at_the_start():
    result = invoke("design", "--config", paper_config("fig09_small_error"), "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    start = data["lemma3_at_start"]
    expected = simulation.lemma3_at(load_config(FIG09))
    assert start["needed_gain"] == pytest.approx(list(expected["needed_gain"]))
    assert data["sliding"]["shared_rate"] == pytest.approx(0.1794)
