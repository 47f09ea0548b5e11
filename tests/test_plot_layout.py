"""Every figure's layout: no text or legend beyond the canvas, no text on another.

Each kind ``mlflc plot`` makes (every per-run kind, ``compare``, the last frame of ``animate``),
every sweep figure (heat map, scatter, line, bars) and the stability figure is drawn
in-process from short walks, tiny sweeps or synthetic numbers, at the resolution of the
saved files, and every text the renderer actually draws (titles, labels, tick labels, legend
entries, colour-bar labels, contour and rule labels, table cells) is measured. A text's
extent includes its background box where it has one: that box is what covers its neighbours.
"""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.transforms import Bbox

from conftest import PAPER
from mlflc import fuzzy, plots
from mlflc.plots import stick
from mlflc.plots.style import RC
from plot_helpers import make_run, make_sweep, speed_change_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

#: Overlaps and overhangs below this many pixels are rounding, not a collision.
TOLERANCE_PX = 0.5


def drawn_texts(fig, dpi: float):
    """Draw ``fig`` at ``dpi``; return the renderer, every non-empty text drawn and every legend."""
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    texts: dict[int, object] = {}
    draw_text = renderer.draw_text

    def recording(gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if mtext is not None and mtext.get_text().strip():
            texts[id(mtext)] = mtext
        return draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

    renderer.draw_text = recording
    # Where texts go does not depend on the pixels of lines, patches and images: skip those.
    for name in ("draw_path", "draw_markers", "draw_path_collection", "draw_quad_mesh", "draw_image"):
        setattr(renderer, name, lambda *args, **kwargs: None)
    fig.draw(renderer)
    legends = [legend for legend in (*fig.legends, *(ax.get_legend() for ax in fig.axes)) if legend is not None]
    return renderer, list(texts.values()), [legend for legend in legends if legend.get_visible()]


def text_extent(text, renderer) -> Bbox:
    """A text's window extent, with its background box if it has one."""
    box = text.get_window_extent(renderer)
    patch = text.get_bbox_patch()
    return Bbox.union([box, patch.get_window_extent(renderer)]) if patch is not None else box


def overlap(a: Bbox, b: Bbox) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > TOLERANCE_PX and min(a.y1, b.y1) - max(a.y0, b.y0) > TOLERANCE_PX


def layout_problems(fig, dpi: float = RC["savefig.dpi"]) -> list[str]:
    """What of ``fig`` extends beyond its canvas or lies on another text, one line each."""
    with matplotlib.rc_context(RC):
        renderer, texts, legends = drawn_texts(fig, dpi)
    canvas = fig.bbox.padded(TOLERANCE_PX)
    named = [(repr(t.get_text()[:60]), text_extent(t, renderer), t) for t in texts]
    problems = []
    for legend in legends:
        box = legend.get_window_extent(renderer)
        name = f"legend {legend.texts[0].get_text()[:40]!r}…"
        if not canvas.containsx(box.x0) or not canvas.containsx(box.x1) or box.y0 < canvas.y0 or box.y1 > canvas.y1:
            problems.append(f"{name} extends beyond the canvas ({box.x0:.0f}–{box.x1:.0f} of {fig.bbox.x1:.0f} px)")
        own = {id(t) for t in legend.texts} | {id(legend.get_title())}
        problems += [f"{name} covers {n}" for n, b, t in named if id(t) not in own and overlap(box, b)]
    for name, box, _ in named:
        if box.x0 < canvas.x0 or box.x1 > canvas.x1 or box.y0 < canvas.y0 or box.y1 > canvas.y1:
            problems.append(f"{name} extends beyond the canvas")
    for k, (name, box, _) in enumerate(named):
        problems += [f"{name} overlaps {other}" for other, b, _ in named[k + 1 :] if overlap(box, b)]
    return problems


def assert_clean(figures: dict) -> None:
    problems = [f"{name}: {line}" for name, fig in figures.items() for line in layout_problems(fig)]
    assert not problems, "\n".join(problems)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("layout-runs")
    walk_config = speed_change_config(out)
    short = "simulation.duration=0.5"
    return {
        # A speed change, its transition step and touchdowns: the longest legends and labels.
        "walk": plots.load_run(make_run(out, walk_config)),
        # The printed actuation falls within a tenth of a second (E5): no touchdown, a red title.
        "fell": plots.load_run(make_run(out, walk_config, "controller.actuation=paper")),
        # Touchdowns just before each whole second: the last one at the end of the run.
        "fig13": plots.load_run(make_run(out, PAPER / "fig13_varying_speed.yaml", "simulation.duration=2")),
        "pole_0.2": plots.load_run(make_run(out, PAPER / "table2_pole_0.2.yaml", short)),
        "pole_1.0": plots.load_run(make_run(out, PAPER / "table2_pole_1.0.yaml", short)),
    }


@pytest.mark.parametrize("run_key", ["walk", "fell", "fig13"])
def test_no_text_of_a_run_figure_is_cut_or_covered(runs, run_key):
    run = runs[run_key]
    figures = {kind: plots.figure(kind, run) for kind in plots.RUN_KINDS}
    with matplotlib.rc_context(RC):
        figures["compare"] = plots.compare_figure([runs["pole_0.2"], runs["pole_1.0"], run])
    assert_clean(figures)


@pytest.mark.parametrize("run_key", ["walk", "fell"])
def test_no_text_of_the_movie_is_cut_or_covered(runs, run_key):
    run = runs[run_key]
    with matplotlib.rc_context(RC):
        fig, show = stick.movie_figure(run)
    # The last frame, with the widest clock; its moving artists drawn with the rest.
    for artist in show(run.time.size - 1):
        artist.set_animated(False)
    assert_clean({"animate": fig})


def test_every_step_is_drawn_whole_inside_its_panel(runs):
    run = runs["fig13"]
    assert run.time[-1] - run.steps["time"][-1] < 0.01, "the walk no longer ends at a touchdown"
    fig = plots.figure("steps", run)
    renderer, _, _ = drawn_texts(fig, RC["savefig.dpi"])
    points = fig.findobj(lambda a: (a.get_gid() or "").startswith(("step-", "scheduled-", "transition-")))
    assert len(points) >= 6
    for line in points:
        frame = line.axes.get_window_extent(renderer)
        xy = line.axes.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
        half = 0.5 * line.get_markersize() * fig.dpi / 72
        assert frame.x0 <= xy[:, 0].min() - half and xy[:, 0].max() + half <= frame.x1, line.get_gid()
        assert frame.y0 <= xy[:, 1].min() - half and xy[:, 1].max() + half <= frame.y1, line.get_gid()


@pytest.mark.parametrize("labels", [5, 7, 9])
def test_the_fsc_contour_labels_leave_the_rule_labels_free(tmp_path, labels):
    config = tmp_path / "fsc.yaml"
    config.write_text(f"name: fsc_{labels}\ncontroller: {{labels: {labels}}}\nsimulation: {{duration: 0.05}}\n")
    run = plots.load_run(make_run(tmp_path, config))
    fig = plots.figure("fsc", run)
    assert_clean({"fsc": fig})
    # Every output level between the extremes but the switching line's is still labelled.
    ax_map = next(ax for ax in fig.axes if any(im.get_gid() == "fsc-surface" for im in ax.images))
    numbers = {
        float(t.get_text().replace("−", "-")) for t in ax_map.texts if not (t.get_gid() or "").startswith("rule-label")
    }
    inner = fuzzy.output_levels(labels)[1:-1]
    expected = {float(f"{level:.2g}") for level in inner if not np.isclose(level, 0.0)}
    assert expected <= numbers, (expected, numbers)


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("layout-sweeps")
    return {
        "grid": make_sweep(
            folder,
            "grid",
            {"grid": {"poles.pairs[0].re": [-6, -3], "poles.pairs[1].re": [3, 6]}, "designs": ["fig09_small_error"]},
        ),
        "random": make_sweep(
            folder,
            "random",
            {"random": {"n": 4, "axes": {"poles.real": "uniform(-1, -0.1)", "controller.gains[0]": [1000, 1500]}}},
        ),
        "line": make_sweep(folder, "line", {"grid": {"poles.real": [-1.0, -0.5, -0.2]}}),
        "bars": make_sweep(folder, "bars", {"designs": ["table2_pole_0.2", "table2_pole_1.0", "fig09_small_error"]}),
    }


def test_no_text_of_a_sweep_figure_is_cut_or_covered(sweeps):
    assert_clean({name: plots.sweep_figure(plots.read_sweep(path)) for name, path in sweeps.items()})


def synthetic_stability(basin: bool) -> dict:
    """The numbers :func:`mlflc.stability.read_stability` gives, made up (the layout depends on their text only)."""
    rng = np.random.default_rng(0)
    multipliers = {
        label: np.append(0.5 * rng.uniform(-1, 1, 5) + 0.2j * rng.uniform(-1, 1, 5), 0.0) for label in ("fd", "fit")
    }
    data = {
        "attrs": {
            "title": "mlflc gait stability of fig09_small_error",
            "verdict": "orbitally stable",
            "config_yaml": "",
        },
        "multipliers": multipliers,
        "max_modulus": {label: (0.4321, 0.3012, 0.7654) for label in ("fd", "fit")},
        "basin": None,
    }
    if basin:
        x, y = np.linspace(-20, 20, 11), np.linspace(-300, 300, 11)
        data["basin"] = {
            "x": x,
            "y": y,
            "x_component": "theta1",
            "y_component": "theta1_rate",
            "x_units": "deg",
            "y_units": "deg/s",
            "outcome": rng.integers(0, 3, (11, 11)),
            "steps": 20,
            "tolerance": 3.0,
            "fixed_point_offset": (-0.75, -148.7),
        }
    return data


def test_no_text_of_the_stability_figure_is_cut_or_covered():
    with matplotlib.rc_context(RC):
        figures = {f"basin={basin}": plots.stability_figure(synthetic_stability(basin)) for basin in (False, True)}
    assert_clean(figures)
