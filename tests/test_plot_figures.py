"""What the figures say: mathtext symbols, the phase portrait's one-step view, whole FSC rule labels,
sweep axes named with their units.

Runs are short walks (the 10 s varying-speed walk simulates in a fraction of a second) and
the sweeps 2 × 2 designs of 0.2 s, written with the real writers.
"""

import dataclasses
import re
import shutil
from collections import Counter
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import QuadMesh
from matplotlib.text import Text

from conftest import PAPER, VARYING
from mlflc import fuzzy, plots
from mlflc.plots.sweep import axis_title
from mlflc.status import RunStatus
from plot_helpers import DPI, make_run, make_sweep, speed_change_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("figure-runs")
    walk_config = speed_change_config(out)
    return {
        "varying": make_run(out, VARYING),
        "walk": make_run(out, walk_config),
        # The printed actuation falls within a tenth of a second (E5): no touchdown at all.
        "fell": make_run(out, walk_config, "controller.actuation=paper"),
        "pole_0.2": make_run(out, PAPER / "table2_pole_0.2.yaml"),
        "pole_1.0": make_run(out, PAPER / "table2_pole_1.0.yaml"),
    }


@pytest.fixture(scope="module")
def loaded(runs):
    return {key: plots.load_run(path) for key, path in runs.items()}


def file_series(run_dir: Path) -> dict:
    with h5py.File(run_dir / "result.h5", "r") as f:
        return {k: f[k][()] for k in ("time", "q", "qd", "q_ref", "qd_ref")} | {"touchdowns": f["steps/time"][()]}


# ----------------------------------------------------------------------------- mathtext

#: The paper's symbols written as plain text (what the figures showed before mathtext).
PLAIN_SYMBOLS = re.compile(r"θ|Σ|Γ|\bE_[ec]\b|\bG_u\b|\bT_m\b|\bU_k\b|x_hip|\b[STux][123]\b")


def drawn_texts(fig) -> list[str]:
    """Every visible text of a figure, after drawing it (a bad mathtext expression raises here)."""
    FigureCanvasAgg(fig).draw()
    return [t.get_text() for t in fig.findobj(Text) if t.get_visible() and t.get_text()]


def all_figures(loaded):
    figures = {kind: plots.figure(kind, loaded["varying"]) for kind in plots.RUN_KINDS}
    figures["compare"] = plots.compare_figure([loaded["pole_0.2"], loaded["pole_1.0"]])
    return figures


def test_no_figure_writes_the_papers_symbols_as_plain_text(loaded):
    for kind, fig in all_figures(loaded).items():
        for text in drawn_texts(fig):
            plain = re.sub(r"\$[^$]*\$", "", text)
            assert not PLAIN_SYMBOLS.search(plain), f"{kind}: {text!r}"


def test_labels_use_the_papers_symbols_in_mathtext(loaded):
    figures = all_figures(loaded)
    for kind in ("trajectories", "compare"):
        labels = [ax.get_ylabel() for ax in figures[kind].axes if ax.get_ylabel()]
        for i in (1, 2, 3):
            assert any(label.startswith(f"$\\theta_{i}$") for label in labels), (kind, labels)
    phase = [ax.get_ylabel() for ax in figures["phase"].axes]
    assert {f"$\\dot\\theta_{i}$ (deg/s)" for i in (1, 2, 3)} == set(phase)
    torques = [ax.get_ylabel() for ax in figures["torques"].axes]
    for l in (1, 2, 3):
        assert f"$u_{l} = -G_{{{l},u}}\\Gamma_{l}$ (N·m)" in torques
    surfaces = [ax.get_ylabel() for ax in figures["surfaces"].axes]
    for l in (1, 2, 3):
        assert f"$S_{l} = \\sum_j G_{{{l},j}}\\,x_j$ (1)" in surfaces
        assert f"$x_{l} = \\theta_{l} - \\theta_{l}^*$ (deg)" in surfaces
    fsc = figures["fsc"].axes[0]
    assert "$E_e = G_1 x_1$" in fsc.get_xlabel() and "$E_c = G_2 x_2$" in fsc.get_ylabel()
    # The speed segments are named θm and T_m, with the units upright outside the math.
    segment_texts = [t.get_text() for t in figures["trajectories"].axes[0].texts]
    assert "$\\theta_m$ = 35°, $T_m$ = 1 s" in segment_texts
    table = next(t for ax in figures["compare"].axes for t in ax.tables)
    headers = [table.get_celld()[(0, c)].get_text().get_text() for c in range(7)]
    assert headers[4:] == [f"rise $\\theta_{i}$ (s)" for i in (1, 2, 3)]


# ----------------------------------------------------------------------------- phase portrait


def schedule_plan(run_dir: Path):
    """θm and T_m in force at a time, from the run's stored config (the step keeps its start's plan)."""
    segments = yaml.safe_load((run_dir / "config.yaml").read_text())["gait"]["schedule"]

    def plan(t):
        return [(s["theta_m_deg"], s["T_m"]) for s in segments if s["from"] <= t][-1]

    return plan


def step_samples(data, step: int) -> np.ndarray:
    """Samples after the touchdown starting step ``step`` (from 1), up to the one ending it."""
    td, t = data["touchdowns"], data["time"]
    after = t >= t[0] if step == 1 else t > td[step - 2]
    return after & (t <= td[step - 1])


def test_phase_portrait_has_a_one_step_view_of_a_settled_middle_step(runs, loaded):
    data = file_series(runs["varying"])
    td = data["touchdowns"]
    plan = schedule_plan(runs["varying"])
    starts = np.concatenate([[data["time"][0]], td[:-1]])
    # Settled: the step before was planned with the same speed segment; the default is their median.
    settled = [k + 1 for k in range(1, td.size) if plan(starts[k]) == plan(starts[k - 1])]
    step = settled[(len(settled) - 1) // 2]
    # It is a step of the steady gait: its duration is within 5 % of the planned period.
    assert abs((td[step - 1] - starts[step - 1]) / plan(starts[step - 1])[1] - 1) < 0.05

    fig = plots.phase_figure(loaded["varying"])
    axes = {ax.get_gid(): ax for ax in fig.axes if ax.get_gid()}
    assert set(axes) == {f"phase-{view}-{i}" for view in ("run", "step") for i in range(3)}
    title = axes["phase-step-0"].get_title()
    assert f"step {step} of {td.size}:" in title
    assert f"{starts[step - 1]:.2f} – {td[step - 1]:.2f} s" in title
    mask = step_samples(data, step)
    for i in range(3):
        lines = {line.get_gid(): line for line in axes[f"phase-step-{i}"].lines if line.get_gid()}
        for gid, angle, rate in ((f"step-actual-{i}", "q", "qd"), (f"step-desired-{i}", "q_ref", "qd_ref")):
            np.testing.assert_allclose(lines[gid].get_xdata(), np.degrees(data[angle][mask, i]), rtol=0, atol=1e-12)
            np.testing.assert_allclose(lines[gid].get_ydata(), np.degrees(data[rate][mask, i]), rtol=0, atol=1e-12)
        # The whole run is still drawn beside it, every sample (broken only at the leg swaps).
        whole = next(line for line in axes[f"phase-run-{i}"].lines if line.get_gid() == f"actual-{i}")
        x = np.asarray(whole.get_xdata())
        np.testing.assert_allclose(x[np.isfinite(x)], np.degrees(data["q"][:, i]), rtol=0, atol=1e-12)
        assert np.isnan(x).sum() == td.size


def test_the_phase_step_is_chosen_through_the_api(runs, loaded, tmp_path):
    data = file_series(runs["varying"])
    fig = plots.phase_figure(loaded["varying"], step=2)
    axes = {ax.get_gid(): ax for ax in fig.axes}
    assert axes["phase-step-0"].get_title().startswith(f"step 2 of {data['touchdowns'].size}:")
    line = next(line for line in axes["phase-step-1"].lines if line.get_gid() == "step-actual-1")
    np.testing.assert_allclose(line.get_xdata(), np.degrees(data["q"][step_samples(data, 2), 1]))
    for bad in (0, data["touchdowns"].size + 1):
        with pytest.raises(ValueError, match="phase step must be between 1 and"):
            plots.phase_figure(loaded["varying"], step=bad)
        with pytest.raises(ValueError, match="phase step"):
            plots.render([loaded["varying"]], ["all"], out=tmp_path / "out", phase_step=bad, jobs=1)
    assert not (tmp_path / "out").exists()
    written = plots.render([loaded["varying"]], ["phase"], out=tmp_path / "ok", dpi=DPI, phase_step=2, jobs=1)
    assert written == [tmp_path / "ok" / "phase.png"]


def test_a_run_without_a_touchdown_shows_all_of_it_as_its_one_step(runs, loaded):
    data = file_series(runs["fell"])
    assert data["touchdowns"].size == 0
    fig = plots.phase_figure(loaded["fell"])
    ax = next(ax for ax in fig.axes if ax.get_gid() == "phase-step-0")
    assert ax.get_title().startswith("step 1 of 1:") and "fell" in ax.get_title()
    line = next(line for line in ax.lines if line.get_gid() == "step-actual-0")
    np.testing.assert_allclose(line.get_xdata(), np.degrees(data["q"][:, 0]))


# ----------------------------------------------------------------------------- FSC rule labels


@pytest.mark.parametrize("labels", [5, 7, 9])
def test_every_fsc_rule_label_is_drawn_whole_and_unclipped(runs, tmp_path, labels):
    config = tmp_path / "fsc.yaml"
    config.write_text(f"name: fsc_{labels}\ncontroller: {{labels: {labels}}}\nsimulation: {{duration: 0.05}}\n")
    run = plots.load_run(make_run(tmp_path, config))
    fig = plots.figure("fsc", run)
    canvas = FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    drawn = []
    draw_text = renderer.draw_text

    def recording(gc, x, y, s, prop, angle, ismath=False, mtext=None):
        drawn.append((s, gc.get_clip_rectangle(), gc.get_clip_path()))
        return draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

    renderer.draw_text = recording
    fig.draw(renderer)
    # The labels drawn are the rule table's output levels U_k, each once per rule centre.
    levels = fuzzy.output_levels(labels)
    h = (labels - 1) // 2
    table = fuzzy.rule_table(levels)
    expected = Counter(f"$U_{{{int(np.argmin(np.abs(levels - v))) - h}}}$" for v in table.flat)
    rule_labels = [(s, rect, path) for s, rect, path in drawn if re.fullmatch(r"\$U_\{-?\d+\}\$", s)]
    assert Counter(s for s, _, _ in rule_labels) == expected
    assert all(rect is None and path == (None, None) for _, rect, path in rule_labels), "a rule label is clipped"
    # Each lies wholly inside the map, so that no frame, tick or colour bar covers it.
    ax_map = next(ax for ax in fig.axes if any(im.get_gid() == "fsc-surface" for im in ax.images))
    frame = ax_map.get_window_extent(renderer)
    for text in ax_map.texts:
        if (text.get_gid() or "").startswith("rule-label"):
            box = text.get_window_extent(renderer)
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1, text
    # The rule centres on the edges of the square are drawn whole too.
    centres = [line for line in ax_map.lines if line.get_marker() == "o"]
    assert len(centres) == labels**2 and not any(line.get_clip_on() for line in centres)


# ----------------------------------------------------------------------------- sweep axes


def test_axis_titles_name_the_axis_with_its_units():
    assert axis_title("poles.pairs[0].re", "poles.pairs[0].re", "1/s") == "Re of pole pair 1 (1/s)"
    assert axis_title("poles.pairs[1].im", "poles.pairs[1].im", "1/s") == "Im of pole pair 2 (1/s)"
    assert axis_title("poles.real", "poles.real", "1/s") == "real pole (1/s)"
    assert axis_title("poles.real[1]", "", "") == "real pole 2 (1/s)"
    assert axis_title("controller.gains[2]", "controller.gains[2]", "") == "saturation level $G_{3,u}$ (N·m)"
    assert axis_title("simulation.impact", "simulation.impact", "") == "simulation.impact"
    assert axis_title("gait.schedule[0].T_m", "single-support period", "s") == "single-support period (s)"


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweeps")
    return {
        "grid": make_sweep(folder, "grid", {"grid": {"poles.pairs[0].re": [-6, -3], "poles.pairs[1].re": [3, 6]}}),
        "random": make_sweep(
            folder,
            "random",
            {
                "random": {
                    "n": 4,
                    "axes": {"poles.real": "uniform(-1, -0.1)", "simulation.control_period": [0.001, 0.002]},
                }
            },
        ),
    }


def sweep_axes(path: Path, metric="performance_index"):
    fig = plots.sweep_figure(plots.read_sweep(path, metric))
    return fig.axes[0]


def test_sweep_axes_are_named_with_units(sweeps, tmp_path):
    ax = sweep_axes(sweeps["grid"])
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("Re of pole pair 1 (1/s)", "Re of pole pair 2 (1/s)")
    ax = sweep_axes(sweeps["random"])
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("real pole (1/s)", "simulation.control_period")
    # The names and units come from the file's per-axis attributes.
    edited = Path(shutil.copy(sweeps["random"], tmp_path / "edited.h5"))
    with h5py.File(edited, "r+") as f:
        f["poles.real"].attrs["units"] = "rad/s"
        f["simulation.control_period"].attrs.update({"units": "s", "long_name": "controller period"})
    ax = sweep_axes(edited)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("real pole (rad/s)", "controller period (s)")


# ----------------------------------------------------------------------------- speed changes


@pytest.mark.parametrize("switching", ["nearest_touchdown", "step_start"])
def test_the_figures_mark_where_each_speed_change_took_effect(tmp_path, switching):
    run = plots.load_run(make_run(tmp_path, PAPER / "fig13_varying_speed.yaml", f"gait.switching={switching}"))
    touchdowns = run.steps["time"]
    asked = [segment.start for segment in run.experiment.gait.schedule[1:]]
    # E17's two rules, from the touchdown times alone: the touchdown nearest the change, or the
    # first touchdown at or after it.
    if switching == "nearest_touchdown":
        expected = [touchdowns[np.argmin(np.abs(touchdowns - t))] for t in asked]
    else:
        expected = [touchdowns[touchdowns >= t][0] for t in asked]
    for kind in ("trajectories", "steps"):
        fig = plots.figure(kind, run)
        drawn = sorted({float(line.get_xdata()[0]) for line in fig.findobj(lambda a: a.get_gid() == "speed-change")})
        assert drawn == pytest.approx(expected), kind
    # The transition steps are the steps that begin at those touchdowns; each ends at the next one.
    fig = plots.figure("steps", run)
    (marked,) = [line for line in fig.findobj(lambda a: a.get_gid() == "transition-length")]
    following = [touchdowns[np.flatnonzero(touchdowns == t)[0] + 1] for t in expected]
    assert list(marked.get_xdata()) == pytest.approx(following)
    # The scheduled squares follow the gait each step ran under: the short gait's length for the
    # step that ends after the first change.
    (scheduled,) = [line for line in fig.findobj(lambda a: a.get_gid() == "scheduled-length")]
    robot = run.experiment.robot
    short = (robot.l1 + robot.l3) * np.sin(np.radians(run.experiment.gait.schedule[1].theta_m_deg))
    index = np.flatnonzero(touchdowns == following[0])[0]
    assert scheduled.get_ydata()[index] == pytest.approx(short)


# ----------------------------------------------------------------------------- Lemma 3


def test_the_stability_kind_draws_the_stored_margin_and_occupancy(loaded):
    import h5py

    run = loaded["varying"]
    fig = plots.figure("stability", run)
    with h5py.File(run.source, "r") as f:
        margin = f["stability/margin"][()]
        inside = f["stability/in_boundary_layer"][()].astype(float)
        time = f["time"][()]
    drawn = {a.get_gid(): a for a in fig.findobj(lambda a: a.get_gid() is not None)}
    # A 10 s walk at 1 ms samples is dense: each margin is its band, each band's edges the
    # extremes of the stored samples.
    for l in range(3):
        band = drawn[f"margin-{l}-band"]
        (path,) = band.get_paths()
        ys = path.vertices[:, 1]
        finite = margin[np.isfinite(margin[:, l]), l]
        assert ys.min() == pytest.approx(finite.min()) and ys.max() == pytest.approx(finite.max())
        # The occupancy is the 100 ms centred running fraction of the stored 0/1 samples.
        half = round(0.05 / np.median(np.diff(time)))
        k = time.size // 2
        expected = inside[k - half : k + half + 1, l].mean()
        assert drawn[f"inside-{l}"].get_ydata()[k] == pytest.approx(expected)
    texts = [t.get_text() for t in fig.texts] + [t.get_text() for ax in fig.axes for t in ax.texts]
    held = [t for t in texts if t.startswith("holds ")]
    assert held == [f"holds {np.mean(margin[:, l] > 0):.0%} of the samples" for l in range(3)]


# ----------------------------------------------------------------------------- sweep colours


def made_up_grid(plot, values: np.ndarray, lower: bool):
    """``plot`` (a grid sweep over two pole axes) with an n × n grid of made-up values, every design walked."""
    n = int(np.sqrt(values.size))
    x, y = np.meshgrid(np.linspace(-10, -1, n), np.linspace(1, 10, n), indexing="ij")
    columns = {plot.keys[0]: x.ravel(), plot.keys[1]: y.ravel()}
    status = np.full(values.size, RunStatus.COMPLETED, dtype=np.int8)
    sweep = type(plot.sweep)(values, status, [""] * values.size, columns, 0, lower)
    return dataclasses.replace(plot, grid_shape=(n, n), sweep=sweep)


@pytest.mark.parametrize("lower", [True, False])
def test_the_heat_map_tells_the_good_designs_apart_and_stars_the_best(sweeps, lower):
    # Walks crowd at the good end, as in the shipped sweep (three quarters of its cells between
    # 6.5 and 12.8, the rest up to 167).
    u = np.random.default_rng(3).uniform(size=144) ** 4
    values = 6.5 * (165 / 6.5) ** (u if lower else 1 - u)
    plot = made_up_grid(plots.read_sweep(sweeps["grid"]), values, lower)
    fig = plots.sweep_figure(plot)
    (mesh,) = [c for c in fig.axes[0].collections if isinstance(c, QuadMesh)]
    cells = np.ma.compressed(mesh.get_array())
    colours = np.asarray(mesh.norm(cells), dtype=float)
    # Better values never get a colour of worse ones ...
    order = np.argsort(cells)
    assert np.all(np.diff(colours[order]) >= 0)
    # ... and the better half of the cells spans a good part of the colour range, not one colour.
    better = cells <= np.median(cells) if lower else cells >= np.median(cells)
    assert np.ptp(colours[better]) >= 0.4 * np.ptp(colours)
    # The best design is starred where it is, and named in the legend with its value.
    best = int(np.argmin(values) if lower else np.argmax(values))
    (star,) = fig.findobj(lambda a: a.get_gid() == "best-design")
    np.testing.assert_allclose(star.get_offsets(), [[x[best] for x in plot.sweep.columns.values()]])
    assert f"{values[best]:.4g}" in star.get_label() and f"row {best}" in star.get_label()
    assert star.get_label() in [t.get_text() for legend in fig.legends for t in legend.texts]
