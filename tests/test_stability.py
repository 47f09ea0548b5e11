"""Gait stability: the estimators against maps with known answers, the real gait against its own walks.

Synthetic maps have known fixed points and eigenvalues (built from them); the threshold search
meets a predicate with a known threshold; the real Fig. 9 gait's predicted decay is checked
against an ensemble of walks run here on the kernel directly, not through the code under test.
"""

import dataclasses
import json
import re

import h5py
import numpy as np
import pytest

from conftest import FIG09, ROOT, VARYING, invoke, paper_config
from mlflc import simulation, sinks, stability
from mlflc.config import load_config
from mlflc.ensemble import wilson_interval
from mlflc.stability import estimators as est
from mlflc.stability import fixed_point, intervals, spectrum
from mlflc.stability.search import find_threshold

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

# ----------------------------------------------------------------------------- synthetic maps


def known_linear_map(eigenvalues, seed=3):
    """A real 6×6 matrix with the given eigenvalues (a complex pair as a rotation block), similarity-transformed."""
    blocks = np.zeros((6, 6))
    k = 0
    values = list(eigenvalues)
    while k < 6:
        lam = values[k]
        if abs(np.imag(lam)) > 0:
            re, im = np.real(lam), np.imag(lam)
            blocks[k : k + 2, k : k + 2] = [[re, -im], [im, re]]
            k += 2
        else:
            blocks[k, k] = np.real(lam)
            k += 1
    rng = np.random.default_rng(seed)
    basis = np.eye(6) + 0.3 * rng.standard_normal((6, 6))
    return basis @ blocks @ np.linalg.inv(basis)


EIGENVALUES = [0.6 + 0.3j, 0.6 - 0.3j, -0.45, 0.2, 0.05, -0.8]
FIXED = np.array([-0.5, 0.02, 0.5, 2.0, 0.3, 2.4])


def linear_step(matrix, fixed=FIXED, noise=0.0, seed=0):
    """x ↦ x* + A (x − x*) (+ noise of standard deviation ``noise``) on rows."""
    rng = np.random.default_rng(seed)

    def step(x):
        x = np.atleast_2d(x)
        y = fixed + (x - fixed) @ matrix.T
        return y + noise * rng.standard_normal(y.shape) if noise else y

    return step


def _mix(bits: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser: every output bit depends on every input bit."""
    bits = bits ^ (bits >> np.uint64(30))
    bits = bits * np.uint64(0xBF58476D1CE4E5B9)
    bits = bits ^ (bits >> np.uint64(27))
    bits = bits * np.uint64(0x94D049BB133111EB)
    return bits ^ (bits >> np.uint64(31))


def rough_step(matrix, roughness, fine=0.0, wavelength=3.0, fixed=FIXED, seed=0):
    """A map as rough as the walk's: x* + A (x − x*) + fine structure + a pseudo-random function of x's bits.

    The last term has standard deviation ``roughness`` and changes completely with the last bit of
    x, as the walk's chattering loop does (a 1e-9 dither moves P(x) by its whole scatter); unlike
    noise it is the same on the same start. The fine structure is fine·L·ρ·sin(W (x − x*)/(L ρ) + φ)
    per component (W random, L = ``wavelength``): the mean map is not linear on the scale of a
    few ρ, and its secants there have slopes up to about ``fine``.
    """
    rng = np.random.default_rng(seed)
    coupling, phase = rng.standard_normal((6, 6)), rng.uniform(0, 2 * np.pi, 6)
    golden = np.uint64(0x9E3779B97F4A7C15)
    scale = wavelength * roughness

    def step(x):
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=float)
        bits = x.view(np.uint64)
        with np.errstate(over="ignore"):
            key = np.zeros(len(x), dtype=np.uint64)
            for j in range(6):
                key = _mix(key ^ (bits[:, j] + golden * np.uint64(j + 1)))
            draws = np.stack([_mix(key + golden * np.uint64(i + 7)) for i in range(6)], axis=1)
        uniform = (draws >> np.uint64(11)).astype(float) / 2.0**53  # [0, 1), 53 bits
        offset = x - fixed
        mean = fixed + offset @ matrix.T + fine * scale * np.sin(offset @ coupling.T / scale + phase)
        return mean + (uniform - 0.5) * np.sqrt(12) * roughness

    return step


def analyse_map(step, seed, members, chains=est.SUBENSEMBLES):
    """Fixed point, both Jacobians and their multipliers as :func:`mlflc.stability.analyze` makes them."""
    rng = np.random.default_rng(seed)
    fixed = fixed_point.find_fixed_point(step, FIXED + 0.01, rng, chains=chains)
    jacobians = est.jacobians(step, fixed, rng, members)
    return {
        "fd": spectrum.multipliers(jacobians.fd, jacobians.unit),
        "fit": spectrum.multipliers(jacobians.fit, jacobians.unit),
    }


def matched_distance(found, expected) -> float:
    """Largest distance from each expected eigenvalue to the nearest one found."""
    found = np.asarray(found)
    return max(float(np.min(np.abs(found - e))) for e in expected)


def test_both_estimators_recover_the_eigenvalues_of_a_smooth_linear_map():
    matrix = known_linear_map(EIGENVALUES)
    step = linear_step(matrix)
    rng = np.random.default_rng(1)
    fixed = fixed_point.find_fixed_point(step, FIXED + np.array([0.1, -0.05, 0.2, 0.5, -0.3, 0.1]), rng)
    assert fixed.method == "newton" and "smooth" in fixed.reason
    np.testing.assert_allclose(fixed.x, FIXED, atol=1e-10)
    jacobians = est.jacobians(step, fixed, rng, members=40)
    unit, fd, fit = jacobians.unit, jacobians.fd, jacobians.fit
    np.testing.assert_allclose(unit, fixed_point.smooth_unit(fixed.x))
    for estimate in (fd, fit):
        np.testing.assert_allclose(estimate.matrix, matrix, atol=1e-6)
        m = spectrum.multipliers(estimate, unit)
        assert matched_distance(m.values, EIGENVALUES) < 1e-6
        assert m.max_modulus == pytest.approx(0.8, abs=1e-6)
        assert m.interval[0] == pytest.approx(0.8, abs=1e-6) and m.interval[1] == pytest.approx(0.8, abs=1e-6)
    assert stability.verdict(spectrum.multipliers(fd, unit), spectrum.multipliers(fit, unit)) == "orbitally stable"


def test_an_unstable_map_is_called_unstable():
    matrix = known_linear_map([1.3, 0.2, 0.1, -0.3, 0.5, 0.0])
    step = linear_step(matrix)
    rng = np.random.default_rng(2)
    fixed = fixed_point.find_fixed_point(step, FIXED + 0.01, rng)  # Newton needs no stable cycle
    np.testing.assert_allclose(fixed.x, FIXED, atol=1e-10)
    jacobians = est.jacobians(step, fixed, rng, members=40)
    fd, fit = spectrum.multipliers(jacobians.fd, jacobians.unit), spectrum.multipliers(jacobians.fit, jacobians.unit)
    assert fd.max_modulus == pytest.approx(1.3, abs=1e-6)
    assert stability.verdict(fd, fit) == "unstable"


def test_a_rough_map_gets_the_mean_of_settled_steps_and_intervals_that_cover_the_truth():
    matrix = known_linear_map([0.5, -0.4, 0.3, 0.2, 0.1, 0.0], seed=5)
    noise = 0.01
    step = linear_step(matrix, noise=noise, seed=7)
    rng = np.random.default_rng(3)
    fixed = fixed_point.find_fixed_point(step, FIXED + 0.05, rng)
    assert fixed.method == "mean" and "rough" in fixed.reason
    assert np.all(np.abs(fixed.x - FIXED) < 4 * fixed.standard_error + 1e-12)
    jacobians = est.jacobians(step, fixed, rng, members=3000)
    unit, fit, fd = jacobians.unit, jacobians.fit, jacobians.fd
    assert np.all((unit > 0.5 * noise) & (unit < 2 * noise))  # the spread of one step is the noise
    for estimate in (fit, fd):
        m = spectrum.multipliers(estimate, unit)
        assert m.interval[0] < 0.5 < m.interval[1]
    np.testing.assert_allclose(fit.residual * unit, noise, rtol=0.05)  # what the fit leaves is the noise


def test_the_jackknife_interval_of_a_mean_is_students_t_interval():
    from scipy import stats

    for dof in (10, 23, 100):
        assert intervals.student_t_quantile(0.975, dof) == pytest.approx(stats.t.ppf(0.975, dof), abs=1e-4)
    values = np.random.default_rng(8).normal(3.0, 2.0, 24)
    leave_one_out = (values.sum() - values) / (values.size - 1)
    low, high = intervals.jackknife_interval(leave_one_out, values.mean())
    expected = stats.t.interval(0.95, values.size - 1, values.mean(), stats.sem(values))
    np.testing.assert_allclose((low, high), expected, rtol=1e-4)  # a mean has no bias to correct


# Eigenvalues like Fig. 7's (one large, a complex pair) and like Fig. 9's (all near the noise).
COVERAGE_MAPS = {
    "moderate": [-0.55, 0.35 + 0.1j, 0.35 - 0.1j, 0.1, 0.02, 0.0],
    "small": [0.1, -0.06 + 0.06j, -0.06 - 0.06j, 0.04, 0.02, 0.0],
}


@pytest.mark.parametrize("eigenvalues", COVERAGE_MAPS.values(), ids=COVERAGE_MAPS.keys())
def test_intervals_hold_the_pooled_estimate_from_seed_to_seed(eigenvalues):
    # A map as rough as the walk's, with fine structure on the scale of a few ρ; 24 analyses with
    # their own seeds against one with all their runs together (the pooled estimate).
    step = rough_step(known_linear_map(eigenvalues, seed=5), roughness=0.01, fine=0.6)
    seeds, members = 24, 240
    pooled = analyse_map(step, 1000, seeds * members, chains=seeds * est.SUBENSEMBLES)
    held = {"fd": 0, "fit": 0}
    for seed in range(seeds):
        for label, m in analyse_map(step, seed, members).items():
            assert m.determined, (seed, label, m.undetermined)
            assert m.interval[0] <= m.max_modulus <= m.interval[1], (seed, label, m.describe())
            held[label] += m.interval[0] <= pooled[label].max_modulus <= m.interval[1]
    for label, count in held.items():
        low, high = wilson_interval(count, seeds)
        assert low <= intervals.CONFIDENCE <= high, (label, count, seeds, pooled[label].max_modulus)


def test_a_map_too_rough_at_the_probed_scale_leaves_the_multiplier_undetermined():
    # Slopes of the mean map up to 3 that change over 3ρ: secants at the finite differences' 4ρ
    # depend on where and how far they reach, so the sub-ensembles disagree far beyond their scatter.
    step = rough_step(known_linear_map([0.5, -0.4, 0.3, 0.2, 0.1, 0.0], seed=5), roughness=0.01, fine=3.0)
    found = analyse_map(step, 0, members=240)
    assert not found["fd"].determined and "too rough" in found["fd"].undetermined
    assert found["fd"].describe().startswith("undetermined (")
    assert stability.verdict(found["fd"], found["fit"]) == "undetermined"
    # The same map without the fine structure is linear at every scale: determined, and stable.
    plain = analyse_map(rough_step(known_linear_map([0.5, -0.4, 0.3, 0.2, 0.1, 0.0], seed=5), 0.01), 0, 240)
    assert plain["fd"].determined and plain["fit"].determined
    assert stability.verdict(plain["fd"], plain["fit"]) == "orbitally stable"


def test_the_section_normal_multiplier_is_identified_and_left_out():
    # A map onto the plane θ1 + θ3 = 0 (the touchdown surface of equal legs): nᵀ A = 0.
    normal = np.array([1.0, 0, 1, 0, 0, 0]) / np.sqrt(2)
    projector = np.eye(6) - np.outer(normal, normal)
    matrix = projector @ known_linear_map([0.7, 0.3 + 0.2j, 0.3 - 0.2j, -0.1, 0.4, 0.2], seed=11)
    fixed = np.array([-0.5, 0.0, 0.5, 2.0, 0.3, 2.4])
    step = linear_step(matrix, fixed)
    unit = fixed_point.smooth_unit(fixed)
    ensembles = [est.SubEnsemble(fixed, unit, 1.0)] * est.SUBENSEMBLES
    estimate = est.fit_jacobian(step, ensembles, unit, np.random.default_rng(4), members=40, dither=0.0)
    m = spectrum.multipliers(estimate, unit, normal=normal)
    assert abs(m.section_normal) < 1e-6
    # The map restricted to the plane, in coordinates (θ1, θ2, θ̇1, θ̇2, θ̇3) with θ3 = −θ1.
    embed = np.zeros((6, 5))
    embed[[0, 1, 3, 4, 5], range(5)] = 1
    embed[2, 0] = -1
    restricted = np.linalg.eigvals((matrix @ embed)[[0, 1, 3, 4, 5]])
    assert matched_distance(m.values[:5], restricted) < 1e-6
    assert m.max_modulus == pytest.approx(np.max(np.abs(restricted)), abs=1e-6)


# ----------------------------------------------------------------------------- threshold search


def test_the_k_section_finds_a_known_threshold_to_its_tolerance():
    calls = []

    def survives(values):
        calls.append(len(values))
        return [v < 37.3 for v in values]

    t = find_threshold(survives, tolerance=0.05, first=1.0, cap=1000.0)
    assert t.survived < 37.3 <= t.failed and t.failed - t.survived <= 0.05
    assert t.non_monotone == 0 and t.bounded
    assert max(calls) <= 7 and t.rounds == len(calls)


def test_the_search_reports_a_cap_and_survival_that_is_not_monotone():
    everything = find_threshold(lambda v: [True] * len(v), 0.1, 1.0, 50.0)
    assert everything.survived == 50.0 and not everything.bounded
    odd = find_threshold(lambda v: [x < 3.7 or 15 < x < 20 for x in v], 0.01, 1.0, 100.0)
    assert odd.survived < 3.7 <= odd.failed and odd.failed - odd.survived <= 0.01
    assert odd.non_monotone > 0


# ----------------------------------------------------------------------------- the real gait


@pytest.fixture(scope="module")
def fig09_stability():
    basin = stability.parse_basin("theta1,theta1_rate", "-5:5:3,0:600:2")
    return stability.analyze(load_config(FIG09), stability.StabilityOptions(members=240, seed=1, basin=basin))


def test_fig09_fixed_point_is_on_the_touchdown_surface_and_the_map_is_rough(fig09_stability):
    r = fig09_stability
    assert r.fixed_point.method == "mean"  # Newton is refused: a 1e-9 dither moves P(x) by its scatter
    assert np.max(r.roughness.spread) > 1e-3
    assert abs(r.fixed_point.x[0] + r.fixed_point.x[2]) < 1e-9  # equal legs: θ3 = −θ1 just after an exchange
    for m in (r.multipliers_fd, r.multipliers_fit):
        assert abs(m.section_normal) < 1e-6


def test_fig09_basin_its_own_start_converges_and_a_fast_forward_start_falls(fig09_stability):
    b = fig09_stability.basin
    converges, falls = stability.OUTCOMES.index("converges"), stability.OUTCOMES.index("falls")
    assert b.options.x.values.tolist() == [-5, 0, 5] and b.options.y.values.tolist() == [0, 600]
    assert b.outcome[0, 1] == converges  # the experiment's own start: it walks 10 s onto the gait
    assert np.all(b.outcome[1] == falls)  # 600 deg/s more on the stance leg (10.5 rad/s)
    assert np.all(np.isnan(b.distance[1])) and np.all(b.exchanges[1] < b.options.steps)


def observed_gains(experiment, fixed, unit, scale, members, n_steps, seed):
    """RMS gain of the k-step response of walks run on the kernel here, without the regression's noise."""
    inputs = simulation.kernel_inputs(experiment)
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((members, 6)) * scale
    states = np.full((members, n_steps, 6), np.nan)
    for i in range(members):
        run = dataclasses.replace(
            inputs, y0=fixed + z[i] * unit, options=inputs.options._replace(stop_after_touchdowns=n_steps)
        )
        sink = sinks.MemorySink(series=False)
        if simulation.run_kernel(run, sink)["status"] == "completed":
            states[i] = sink.steps()["state_after"][:n_steps]
    ok = np.isfinite(states).all(axis=(1, 2))
    design = np.hstack([z[ok], np.ones((ok.sum(), 1))])
    inverse_trace = np.trace(np.linalg.inv(design.T @ design)[:6, :6])
    gains = []
    for k in range(n_steps):
        w = (states[ok, k] - fixed) / unit
        coefficients, *_ = np.linalg.lstsq(design, w, rcond=None)
        residual = w - design @ coefficients
        noise = np.sum(residual**2) / (ok.sum() - 7) * inverse_trace
        gains.append(np.sqrt(max(0.0, np.sum(coefficients[:6] ** 2) - noise) / 6))
    return np.array(gains), int(ok.sum())


def test_fig09_predicted_decay_matches_the_walks(fig09_stability):
    r = fig09_stability
    assert r.verdict == "orbitally stable"
    members = 300
    observed, walked = observed_gains(
        r.experiment, r.fixed_point.x, r.unit, r.options.fit_scale, members, r.options.decay_steps, seed=99
    )
    assert walked > 0.95 * members
    # The sampling error of the observed gain: that of the analysis's own decay check, scaled to these members.
    observed_sd = r.decay.observed_sd * np.sqrt(r.decay.members / walked)
    allowed = 3 * np.hypot(r.decay.predicted_sd, observed_sd)
    assert np.all(np.abs(observed - r.decay.predicted) <= allowed), (observed, r.decay.predicted, allowed)
    assert observed[0] < 1 and observed[-1] < observed[0]  # a perturbation decays, as |λ| < 1 says
    assert r.decay.modulus_power[-1] == pytest.approx(r.max_modulus**r.options.decay_steps)


def page_rows(page: str) -> dict:
    """The rows of a markdown table: first cell -> the other cells."""
    rows = [line.strip().strip("|").split(" | ") for line in page.splitlines() if line.startswith("| ")]
    return {cells[0].strip(): [c.strip() for c in cells[1:]] for cells in rows}


def test_the_stability_page_shows_what_the_analysis_measured(fig09_stability):
    from mlflc.stability import figures

    r = fig09_stability
    page = figures.markdown([r], seconds=1.0)
    rows = page_rows(page)
    assert rows["verdict"][0] == f"**{r.verdict}**"
    assert rows["max \\|λ\\|, least squares"][0] == r.multipliers_fit.describe()
    assert rows["max \\|λ\\|, finite differences"][0] == r.multipliers_fd.describe()
    assert rows["basin slice: converge, off the cycle, fall"][0] == ", ".join(str(v) for v in r.basin.counts().values())
    assert "push forward" not in rows  # not searched
    assert figures.main(["stability.txt"]) == 2  # usage: nothing run, nothing written


# ----------------------------------------------------------------------------- command line and file


BAD_INPUT = [
    ([str(VARYING)], "segments"),
    ([FIG09, "--basin", "theta9,theta1"], "unknown component"),
    ([FIG09, "--basin", "theta1,theta1"], "two different"),
    ([FIG09, "--basin", "theta1,theta1_rate", "--basin-range=10:-10:5,-1:1:3"], "reversed"),
    ([FIG09, "--basin", "theta1,theta1_rate", "--basin-range=5:5:3,-1:1:3"], "reversed"),
    ([FIG09, "--basin", "theta1,theta1_rate", "--basin-range=-5:5:0,-1:1:3"], "COUNT"),
    ([FIG09, "--basin-range=-5:5:3,-1:1:3"], "go with --basin"),
    ([FIG09, "--members", "0"], "--members"),
    ([FIG09, "--push-step", "2"], "go with --push"),
    ([FIG09, "--push", "--push-phase", "1.5"], "--push-phase"),
    ([FIG09, "--basin", "theta1,theta2", "--basin-steps", "-1"], "--basin-steps"),
    ([str(paper_config("fig09_small_error")), "gait.schedule[0].T_m=-1"], "T_m"),
    ([str(FIG09.parent)], "exactly one experiment file"),
    ([FIG09, "--seed", "-1"], "--seed"),
    ([FIG09, "--members", "1000000"], "--members must be at most 100,000"),
    ([FIG09, "--decay-steps", "1000000"], "--decay-steps must be at most 1,000"),
    ([FIG09, "--members", "100000", "--decay-steps", "100"], "--members × --decay-steps is 10,000,000 steps"),
    ([FIG09, "--survive-steps", "1000000000"], "--survive-steps must be at most 1,000"),
    ([FIG09, "--push", "--push-step", "999"], "--push-step + --survive-steps is 1,009 steps"),
    ([FIG09, "--push", "--push-tol", "1e-300"], "--push-tol must be >= 0.001"),
    ([FIG09, "--basin", "theta1,theta1_rate", "--basin-range=-1:1:1000000,-1:1:1000000"], "basin's starts"),
    ([FIG09, "--basin", "theta1,theta1_rate", "--basin-steps", "5000"], "--basin-steps must be at most 1,000"),
]


@pytest.mark.parametrize(("arguments", "words"), BAD_INPUT)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, arguments, words):
    out = tmp_path / "out"
    result = invoke("stability", *arguments, "--out", out)
    assert result.exit_code == 2, result.output
    assert words in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("workers", ["-1", "0", "100000"])
def test_a_worker_count_out_of_range_is_a_usage_error(tmp_path, workers):
    result = invoke("stability", FIG09, "--workers", workers, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "--workers" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


def test_a_disturbance_at_a_fixed_time_is_refused(tmp_path):
    result = invoke(
        "stability", FIG09, "disturbances=[{type: push, start: 1.0, duration: 0.1, force: 50}]", "--out", tmp_path / "o"
    )
    assert result.exit_code == 2 and "non-periodic" in result.output


def test_the_file_is_netcdf_with_units_and_the_numbers_of_the_summary(tmp_path):
    xr = pytest.importorskip("xarray")
    out = tmp_path / "out"
    arguments = ["stability", FIG09, "--members", "24", "--decay-steps", "2", "--workers", "2", "--out", out, "--json"]
    arguments += ["--push", "--push-tol", "100", "--survive-steps", "1", "--repeats", "1"]
    arguments += ["--basin", "theta1,theta1_rate", "--basin-range=-40:40:3,-200:200:2", "--basin-steps", "2"]
    result = invoke(*arguments)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    path = out / summary["file"].split("/")[-1]
    assert path.exists() and not list(out.glob("*.partial"))
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["kind"] == "mlflc-stability"
        for name, variable in ds.variables.items():
            assert "units" in variable.attrs and "long_name" in variable.attrs, name
        assert ds["basin_outcome"].dims == ("basin_y", "basin_x") and ds["basin_outcome"].shape == (2, 3)
        np.testing.assert_allclose(ds["fixed_point"].values, summary["fixed_point"]["x"])
        np.testing.assert_allclose(ds["multipliers_fit_modulus"].values, summary["least_squares"]["modulus"])
        assert ds["push_survived"].sel(direction="forward").item() == summary["push"]["forward_Ns"]["survived"]
        assert set(np.unique(ds["basin_outcome"].values)) <= {0, 1, 2}
    with h5py.File(path) as f:
        for name, ds in f.items():
            if not ds.is_scale:
                for axis in range(ds.ndim):
                    assert len(ds.dims[axis]) == 1, (name, axis)  # a dimension scale on every axis
    drawn = invoke("plot", path, "--json")
    assert drawn.exit_code == 0, drawn.output
    (figure,) = json.loads(drawn.stdout)
    assert figure.endswith("stability.png")


def test_a_new_file_never_replaces_an_existing_one(tmp_path):
    from mlflc.storage import utc_now

    experiment = load_config(FIG09)
    options = stability.StabilityOptions()
    moment = utc_now()
    first = stability.output_path(tmp_path, experiment, options, moment)
    first.write_bytes(b"somebody's file")
    second = stability.output_path(tmp_path, experiment, options, moment)
    assert second != first and not second.exists()
    assert first.read_bytes() == b"somebody's file"


def test_the_multiplier_pairing_is_scipys_optimal_assignment():
    from types import SimpleNamespace

    from scipy.optimize import linear_sum_assignment

    from mlflc.stability.spectrum import eigenvalue_spread

    rng = np.random.default_rng(7)
    for count in (1, 3, 6):
        a = SimpleNamespace(values=rng.normal(size=6) + 1j * rng.normal(size=6))
        b = SimpleNamespace(values=rng.normal(size=6) + 1j * rng.normal(size=6))
        distance = np.abs(a.values[:count, None] - b.values[None, :count])
        rows, cols = linear_sum_assignment(distance)
        assert eigenvalue_spread(a, b, count) == pytest.approx(distance[rows, cols].max())


# ----------------------------------------------------------------------------- the documents' figures


def quoted_intervals(text: str) -> list[tuple[float, float, float]]:
    """Every ``0.078 (95 % interval 0.000–0.159)`` (or ``0.070 (0.061–0.133)``) in ``text``, in order."""
    pattern = r"(\d+\.\d+) \((?:95 % interval )?(\d+\.\d+)–(\d+\.\d+)\)"
    return [(float(a), float(b), float(c)) for a, b, c in re.findall(pattern, text)]


def test_the_guide_quotes_the_generated_page_and_it_agrees_with_the_report_within_the_intervals():
    guide_page = (ROOT / "docs" / "guide" / "gait-stability.md").read_text()
    section = guide_page[guide_page.index("## What it measures on the paper's designs") :]
    section = re.split(r"\n#{1,2} ", section)[0]  # up to the next heading of its level or above
    assert "[docs/stability.md](../stability.md)" in section and "make stability" in section
    assert not re.search(r"\|λ\\?\|[^|\n]*\d\.\d", section), "max |λ| typed into the guide"
    page = (ROOT / "docs" / "stability.md").read_text()
    assert "Written by `make stability`" in page
    rows = page_rows(page)
    fig09 = [quoted_intervals(rows[f"max \\|λ\\|, {words}"][0])[0] for words in ("least squares", "finite differences")]
    report = json.loads((ROOT / "docs" / "reproduction" / "report.json").read_text())
    (claim,) = [c for c in report["claims"] if c["id"] == "fig09-gait-stable"]
    reported = quoted_intervals(claim["checks"][0]["observed"])
    assert len(reported) == 2
    for (estimate, low, high), (other, other_low, other_high) in zip(fig09, reported):
        assert low <= estimate <= high and other_low <= other <= other_high
        assert low <= other_high and other_low <= high, (fig09, reported)  # the intervals overlap
