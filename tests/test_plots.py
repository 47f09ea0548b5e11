"""``mlflc plot``: every kind renders from short runs, what is drawn is the file's data, bad input exits 2.

The runs are simulated once per module (a 1.2 s walk with a speed change, the two Table 2
designs and a run that falls) and written with the real run-directory writer.
"""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image

from conftest import PAPER, invoke
from mlflc import fuzzy, plots
from mlflc.plots.stick import footholds, stick_sample_indices
from mlflc.plots.time_series import min_max_band, running_mean, torque_bounds
from plot_helpers import DPI, image_size, lines_by_gid, make_run, one_line_error, speed_change_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot-runs")
    config = speed_change_config(out)
    return {
        "walk": make_run(out, config),
        "pole_0.2": make_run(out, PAPER / "table2_pole_0.2.yaml"),
        "pole_1.0": make_run(out, PAPER / "table2_pole_1.0.yaml"),
        # The printed actuation falls within a tenth of a second (E5): no touchdown at all.
        "fell": make_run(out, config, "controller.actuation=paper"),
    }


@pytest.fixture(scope="module")
def walk(runs):
    return plots.load_run(runs["walk"])


@pytest.fixture(scope="module")
def walk_file(runs):
    with h5py.File(runs["walk"] / "result.h5", "r") as f:
        return {
            "time": f["time"][()],
            "q": f["q"][()],
            "q_ref": f["q_ref"][()],
            **{k: f[k][()] for k in ("stance_foot", "hip", "torso_com", "swing_foot", "torque")},
            "steps": {k: f["steps"][k][()] for k in f["steps"]},
        }


def test_the_short_walk_has_what_the_figures_need(walk):
    # Otherwise the touchdown marks, schedule shading and steps panels would go untested.
    assert walk.status == "completed"
    assert walk.steps["time"].size >= 2
    assert len(walk.schedule) == 2


def test_all_writes_every_static_kind_and_an_index(runs, walk):
    result = invoke("plot", runs["walk"], "--kind", "all", "--dpi", DPI, "--json")
    assert result.exit_code == 0, result.output
    written = [Path(p) for p in json.loads(result.stdout)]
    plot_dir = runs["walk"] / "plots"
    assert written == [plot_dir / f"{k}.png" for k in plots.RUN_KINDS] + [plot_dir / "index.html"]
    for kind in plots.RUN_KINDS:
        with Image.open(plot_dir / f"{kind}.png") as image:
            assert image.format == "PNG"
            assert image.size == image_size(plots.figure(kind, walk), DPI), kind
    page = (plot_dir / "index.html").read_text(encoding="utf-8")
    for kind in plots.RUN_KINDS:
        assert f"src='{kind}.png'" in page
    assert "performance_index" in page and "plot_speed_change" in page
    assert "theta_m_deg: 20" in page  # the resolved configuration
    assert not list(plot_dir.glob("*.partial*"))


def test_drawing_again_overwrites_the_derived_files(runs):
    first = invoke("plot", runs["walk"], "--kind", "steps", "--dpi", DPI, "--json")
    target = Path(json.loads(first.stdout)[0])
    target.write_bytes(b"stale")
    again = invoke("plot", runs["walk"], "--kind", "steps", "--dpi", DPI, "--json")
    assert again.exit_code == 0
    with Image.open(target) as image:
        assert image.format == "PNG"


def test_animate_writes_a_gif_of_the_walk(runs, walk, tmp_path):
    result = invoke("plot", runs["walk"], "--kind", "animate", "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == [str(tmp_path / "animate.gif")]
    frames = plots.stick.animation_frames(walk.time, fps=20.0, speed=1.0)
    with Image.open(tmp_path / "animate.gif") as gif:
        assert gif.n_frames == frames.size
        assert gif.info["duration"] == 50
        first = next(plots.stick.movie_frames(walk))[1]
        assert gif.size == (first.shape[1], first.shape[0])


def test_mp4_pipes_every_frame_into_ffmpeg(walk, tmp_path, monkeypatch):
    # A stand-in ffmpeg that stores the number of bytes it was fed as the "video".
    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text(
        f"#!{sys.executable}\nimport sys\nn = len(sys.stdin.buffer.read())\nopen(sys.argv[-1], 'w').write(str(n))\n"
    )
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake.parent}{os.pathsep}{os.environ['PATH']}")
    path = plots.animate(walk, tmp_path / "walk.mp4", fps=10.0)
    height, width, _ = next(plots.stick.movie_frames(walk, fps=10.0))[1].shape
    n_frames = plots.stick.animation_frames(walk.time, fps=10.0, speed=1.0).size
    assert int(path.read_text()) == n_frames * width * height * 3


@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_vector_formats(runs, tmp_path, fmt, magic):
    result = invoke("plot", runs["walk"], "--kind", "trajectories", "--format", fmt, "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    assert Path(json.loads(result.stdout)[0]) == tmp_path / f"trajectories.{fmt}"
    assert (tmp_path / f"trajectories.{fmt}").read_bytes().startswith(magic)


def test_trajectories_draw_the_file_angles_in_degrees(walk, walk_file):
    lines = lines_by_gid(plots.trajectories_figure(walk))
    for i in range(3):
        for gid, series in ((f"actual-{i}", "q"), (f"desired-{i}", "q_ref")):
            np.testing.assert_array_equal(lines[gid].get_xdata(), walk_file["time"])
            np.testing.assert_allclose(lines[gid].get_ydata(), np.degrees(walk_file[series][:, i]), rtol=0, atol=1e-12)
    assert lines["desired-0"].get_linestyle() == ":"
    assert lines["actual-0"].get_linestyle() == "-"


def test_trajectories_mark_every_touchdown(walk, walk_file):
    fig = plots.trajectories_figure(walk)
    for ax in fig.axes:
        verticals = sorted(
            line.get_xdata()[0] for line in ax.lines if not line.get_gid() and line.get_linestyle() == "--"
        )
        np.testing.assert_allclose(verticals, walk_file["steps"]["time"])


def test_stick_segments_are_the_world_positions(walk, walk_file):
    interval = 0.05
    fig = plots.stick_figure(walk, interval=interval, row_length=0.6)
    index = stick_sample_indices(walk_file["time"], interval)
    np.testing.assert_allclose(np.diff(walk_file["time"][index]), interval, atol=1e-9)
    collections = {}
    for ax in fig.axes:
        assert ax.get_aspect() == 1.0  # metres are metres both ways
        for collection in ax.collections:
            if collection.get_gid():
                collections.setdefault(collection.get_gid(), []).extend(collection.get_segments())
    expected = {"stance-leg": ("stance_foot", "hip"), "torso": ("hip", "torso_com"), "swing-leg": ("hip", "swing_foot")}
    for gid, (a, b) in expected.items():
        drawn = np.array(collections[gid])
        np.testing.assert_array_equal(drawn, np.stack([walk_file[a][index], walk_file[b][index]], axis=1))
    assert len([ax for ax in fig.axes if ax.collections]) >= 2  # wrapped into rows


def test_footholds_are_where_the_stance_foot_stood(walk, walk_file):
    stance_x = walk_file["stance_foot"][:, 0]
    placements = np.concatenate([[stance_x[0]], stance_x[1:][np.diff(stance_x) != 0]])
    np.testing.assert_allclose(footholds(walk), placements, atol=1e-12)
    drawn = np.concatenate(
        [line.get_xdata() for ax in plots.stick_figure(walk).axes for line in ax.lines if line.get_gid() == "footholds"]
    )
    np.testing.assert_allclose(np.unique(drawn), placements, atol=1e-12)


def test_steps_draw_the_step_table(walk, walk_file):
    lines = lines_by_gid(plots.steps_figure(walk))
    for key in ("length", "duration", "hip_height"):
        np.testing.assert_array_equal(lines[f"step-{key}"].get_xdata(), walk_file["steps"]["time"])
        np.testing.assert_array_equal(lines[f"step-{key}"].get_ydata(), walk_file["steps"][key])
    # Steps that start after 0.5 s are planned with θm = 20° and T_m = 0.4 s.
    start = walk_file["steps"]["time"] - walk_file["steps"]["duration"]
    np.testing.assert_allclose(lines["scheduled-duration"].get_ydata(), np.where(start >= 0.5, 0.4, 0.5))


def test_torque_saturation_levels_bound_the_stored_torques(walk, walk_file):
    control_bound, motor_bound = torque_bounds(walk)
    np.testing.assert_allclose(control_bound, [1500, 1000, 1500])
    np.testing.assert_allclose(motor_bound, [4000, 2500, 1500])
    assert np.all(np.abs(walk_file["torque"]) <= motor_bound + 1e-6)
    fig = plots.torques_figure(walk)
    levels = sorted({abs(line.get_ydata()[0]) for ax in fig.axes for line in ax.lines if line.get_color() == "#B00020"})
    np.testing.assert_allclose(levels, [1000, 1500, 2500, 4000])


def test_min_max_band_keeps_every_extreme():
    rng = np.random.default_rng(3)
    time = np.linspace(0.0, 10.0, 10_001)
    values = np.sign(rng.standard_normal(time.size)) * 1500.0
    values[7777] = 3858.0
    band_t, low, high = min_max_band(time, values, columns=500)
    assert band_t.size == 500 and high.max() == 3858.0 and low.min() == -1500.0
    assert min_max_band(time[:100], values[:100], columns=500)[0].size == 100
    np.testing.assert_allclose(running_mean(time, np.full(time.size, 2.0)), 2.0)


def test_fsc_map_is_the_rule_table_at_the_rule_centres(walk):
    fig = plots.fsc_figure(walk)
    image = next(im for ax in fig.axes for im in ax.images if im.get_gid() == "fsc-surface")
    surface = np.asarray(image.get_array())
    table = fuzzy.rule_table(fuzzy.output_levels(7))
    step = (surface.shape[0] - 1) // 6
    # Rows of the image are E_c (y), columns E_e (x); table rows are E_e labels.
    np.testing.assert_allclose(surface[::step, ::step], table.T, atol=1e-12)
    line = lines_by_gid(fig)["switching-line"]
    np.testing.assert_allclose(np.add(line.get_xdata(), line.get_ydata()), 0.0)


def test_compare_overlays_runs_and_prints_table_2(runs, tmp_path):
    result = invoke(
        "plot",
        runs["pole_0.2"],
        runs["pole_1.0"],
        "--kind",
        "compare",
        "--kind",
        "trajectories",
        "--out",
        tmp_path,
        "--dpi",
        DPI,
        "--json",
    )
    assert result.exit_code == 0, result.output
    # Each run in OUT/<run directory name>-<first 8 hex digits of the SHA-256 of its full path>.
    folders = [
        f"{runs[k].name}-{hashlib.sha256(str(runs[k].resolve()).encode()).hexdigest()[:8]}"
        for k in ("pole_0.2", "pole_1.0")
    ]
    assert json.loads(result.stdout) == [str(tmp_path / n / "trajectories.png") for n in folders] + [
        str(tmp_path / "compare.png")
    ]
    loaded = [plots.load_run(runs[k]) for k in ("pole_0.2", "pole_1.0")]
    for run in loaded:
        assert f"{run.metrics['performance_index']:.4g}" in result.stderr
    assert "table2_pole_0.2" in result.stderr and "rise θ1 (s)" in result.stderr
    fig = plots.compare_figure(loaded)
    with Image.open(tmp_path / "compare.png") as image:
        assert image.size == image_size(fig, DPI)
    lines = lines_by_gid(fig)
    for k, run in enumerate(loaded):
        np.testing.assert_allclose(lines[f"actual-{k}-2"].get_ydata(), np.degrees(run.series["q"][:, 2]))
    assert lines["actual-0-0"].get_linestyle() != lines["actual-1-0"].get_linestyle()
    table = next(t for ax in fig.axes for t in ax.tables)
    cells = table.get_celld()
    assert cells[(1, 0)].get_text().get_text() == "table2_pole_0.2"
    assert cells[(2, 3)].get_text().get_text() == f"{loaded[1].metrics['performance_index']:.4g}"


def test_a_run_that_fell_still_draws_every_kind(runs, tmp_path):
    result = invoke("plot", runs["fell"], "--kind", "all", "--out", tmp_path, "--dpi", DPI, "--json")
    assert result.exit_code == 0, result.output
    assert len(json.loads(result.stdout)) == len(plots.RUN_KINDS) + 1
    fell = plots.load_run(runs["fell"])
    assert fell.status == "fell" and fell.steps["time"].size == 0
    assert "(fell)" in plots.trajectories_figure(fell)._suptitle.get_text()


def test_bad_run_files_exit_2_with_one_line(runs, tmp_path):
    assert "no such run" in one_line_error(invoke("plot", tmp_path / "nowhere"))
    truncated = tmp_path / "truncated" / "result.h5"
    truncated.parent.mkdir()
    truncated.write_bytes((runs["walk"] / "result.h5").read_bytes()[:4000])
    one_line_error(invoke("plot", truncated.parent))
    partial = tmp_path / "writing"
    partial.mkdir()
    (partial / "result.h5.partial").write_bytes(b"")
    assert "still being written" in one_line_error(invoke("plot", partial))
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.zeros(3)
    assert "not an mlflc run file" in one_line_error(invoke("plot", other))
    text = tmp_path / "notes.txt"
    text.write_text("not hdf5")
    one_line_error(invoke("plot", text))


@pytest.mark.parametrize(
    "options, message",
    [
        (["--kind", "pie"], "unknown --kind"),
        (["--kind", "compare"], "two or more runs"),
        (["--format", "jpg"], "--format"),
        (["--dpi", "0"], "--dpi"),
        (["--stick-interval", "0"], "--stick-interval"),
        (["--kind", "animate", "--video", "avi"], "--video"),
    ],
)
def test_bad_options_exit_2_with_one_line(runs, tmp_path, options, message):
    line = one_line_error(invoke("plot", runs["walk"], *options, "--out", tmp_path))
    assert message in line
    assert not any(tmp_path.iterdir())


def test_help_does_not_import_the_plotting_stack():
    code = "import sys, mlflc.cli; print(sorted(m for m in ('matplotlib', 'h5py', 'numpy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
