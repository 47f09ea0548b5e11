"""``mlflc plot``: where files go, what index.html links and shows, and damaged run files refused up front.

Runs are short (the two Table 2 designs, 0.5 s, and a 1.2 s walk), written with the real
run-directory writer.
"""

import hashlib
import html.parser
import json
import re
import shutil
from decimal import Decimal
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from PIL import Image

from conftest import PAPER, invoke
from mlflc import plots
from mlflc.plots import stick
from plot_helpers import DPI, files_under, make_run, make_sweep, one_line_error, speed_change_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    return {
        "walk": make_run(out, speed_change_config(out)),
        "pole_0.2": make_run(out, PAPER / "table2_pole_0.2.yaml"),
        "pole_1.0": make_run(out, PAPER / "table2_pole_1.0.yaml"),
    }


def sha8(*parts) -> str:
    return hashlib.sha256("\n".join(str(p) for p in parts).encode()).hexdigest()[:8]


def inside(path: Path, folder: Path) -> bool:
    return Path(path).resolve().is_relative_to(Path(folder).resolve())


class Links(html.parser.HTMLParser):
    """Every ``src`` and ``href`` of a page, and the ids it defines."""

    def __init__(self):
        super().__init__()
        self.targets, self.ids, self.images = [], set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        for name in ("src", "href", "data"):
            if attrs.get(name):
                self.targets.append(attrs[name])
        if tag == "img":
            self.images.append(attrs["src"])


def page_links(page: Path) -> Links:
    parser = Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


def linked_files(page: Path) -> list[Path]:
    return [(page.parent / t).resolve() for t in page_links(page).targets if not t.startswith("#")]


# ----------------------------------------------------------------------------- where files go


@pytest.fixture(scope="module")
def pair(runs, tmp_path_factory):
    """Copies of the two Table 2 runs drawn with ``--kind all``, without and with ``--out``.

    Returns (run folders, their files before, {None | "out": (output folder, written files)}).
    """
    folder = tmp_path_factory.mktemp("pair")
    pair = [Path(shutil.copytree(runs[k], folder / "runs" / runs[k].name)) for k in ("pole_0.2", "pole_1.0")]
    before = {run: files_under(run) for run in pair}
    drawn = {}
    for key, out in ((None, None), ("out", folder / "report")):
        result = invoke("plot", *pair, "--kind", "all", "--dpi", DPI, "--json", *(["--out", out] if out else []))
        assert result.exit_code == 0, result.output
        drawn[key] = (out, [Path(p) for p in json.loads(result.stdout)])
    return pair, before, drawn


def test_several_runs_without_out_share_a_folder_of_their_own(pair):
    runs, before, drawn = pair
    written = drawn[None][1]
    shared = runs[0].parent.resolve() / f"compare-{sha8(*(run.resolve() for run in runs))}"
    assert shared / "compare.png" in written and shared / "index.html" in written
    for path in written:
        owners = [run for run in runs if inside(path, run)]
        if path.parent == shared:
            assert not owners, f"{path} is inside a run folder"
        else:
            assert owners and path.parent == owners[0] / "plots"
    with Image.open(shared / "compare.png") as image:
        assert image.format == "PNG"
    # The runs' own files are untouched; only their plots/ folders are new.
    for run in runs:
        after = {p: v for p, v in files_under(run).items() if not inside(p, run / "plots")}
        assert after == before[run]


def test_several_runs_with_out_put_the_comparison_in_out(pair):
    runs, _, drawn = pair
    out, written = drawn["out"]
    assert out / "compare.png" in written and out / "index.html" in written
    assert all(inside(p, out) for p in written)
    assert {p.parent for p in written} == {out} | {out / f"{run.name}-{sha8(run.resolve())}" for run in runs}


@pytest.mark.parametrize("mode", [None, "out"])
def test_no_run_page_links_into_another_run(pair, mode):
    runs, _, drawn = pair
    pages = [p for p in drawn[mode][1] if p.name == "index.html"]
    assert len(pages) == 3  # one per run and one for both
    run_pages = pages[:2]
    for k, page in enumerate(run_pages):
        other, other_page_folder = runs[1 - k], run_pages[1 - k].parent
        for target in linked_files(page):
            assert target.exists(), f"{page} links to a missing {target}"
            assert not inside(target, other) and not inside(target, other_page_folder), (page, target)
    shared = page_links(pages[2])
    # The page of both links each run's page and shows the comparison.
    assert {(pages[2].parent / t).resolve() for t in shared.targets} >= {p.resolve() for p in run_pages}
    assert "compare.png" in shared.images
    assert all(target.exists() for target in linked_files(pages[2]))


def test_runs_whose_folders_share_a_name_get_their_own_output(runs, tmp_path):
    # Two different runs in folders of the same name, in different places.
    name = "same-name"
    first = Path(shutil.copytree(runs["pole_0.2"], tmp_path / "a" / name))
    second = Path(shutil.copytree(runs["pole_1.0"], tmp_path / "b" / name))
    out = tmp_path / "out"
    outside_before = files_under(tmp_path)
    result = invoke("plot", first, second, "--kind", "all", "--out", out, "--dpi", DPI, "--json")
    assert result.exit_code == 0, result.output
    folders = [out / f"{name}-{sha8(run.resolve())}" for run in (first, second)]
    assert folders[0] != folders[1]
    for folder, experiment in zip(folders, ("table2_pole_0.2", "table2_pole_1.0")):
        assert {p.name for p in folder.iterdir()} == {f"{k}.png" for k in plots.RUN_KINDS} | {"index.html"}
        assert f"<h1>{experiment} " in (folder / "index.html").read_text(encoding="utf-8")
    assert {p.name for p in out.iterdir()} == {f.name for f in folders} | {"compare.png", "index.html"}
    # Nothing outside --out was written or changed.
    outside_after = {p: v for p, v in files_under(tmp_path).items() if not inside(p, out)}
    assert outside_after == outside_before
    assert all(inside(Path(p), out) for p in json.loads(result.stdout))


def test_the_same_run_twice_is_refused(runs, tmp_path):
    line = one_line_error(invoke("plot", runs["walk"], runs["walk"] / "result.h5", "--out", tmp_path / "out"))
    assert "given twice" in line
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    return make_sweep(
        tmp_path_factory.mktemp("sweep"), "grid", {"grid": {"poles.pairs[0].re": [-6, -3], "poles.pairs[1].re": [3, 6]}}
    )


def test_several_sweeps_under_one_out_get_their_own_folders(sweep, tmp_path):
    # Two sweep files of the same name in different folders: one plot each, nothing overwritten.
    copies = []
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        copies.append(Path(shutil.copy(sweep, tmp_path / folder / "grid.h5")))
    result = invoke("plot", *copies, "--out", tmp_path / "out", "--dpi", DPI, "--json")
    assert result.exit_code == 0, result.output
    written = [Path(p) for p in json.loads(result.stdout)]
    assert len(written) == 2 and len({p.parent for p in written}) == 2
    assert all(p.is_file() and p.parent.parent == tmp_path / "out" for p in written)


def test_a_bad_sweep_metric_is_refused_before_runs_are_drawn(runs, sweep, tmp_path):
    result = invoke("plot", runs["walk"], sweep, "--metric", "nonsense", "--out", tmp_path / "out")
    assert result.exit_code == 2 and "unknown metric" in result.stderr
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- index.html


@pytest.fixture(scope="module")
def walk_page(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("walk-page")
    result = invoke("plot", runs["walk"], "--kind", "all", "--kind", "animate", "--out", out, "--dpi", DPI)
    assert result.exit_code == 0, result.output
    return out / "index.html"


def test_index_shows_the_animation(walk_page):
    links = page_links(walk_page)
    assert "animate.gif" in links.images
    with Image.open(walk_page.parent / "animate.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames > 1
    # Every figure, and every in-page link has its target.
    assert set(links.images) == {f"{k}.png" for k in plots.RUN_KINDS} | {"animate.gif"}
    assert {t[1:] for t in links.targets if t.startswith("#")} <= links.ids


def shown_config(page: Path) -> str:
    text = page.read_text(encoding="utf-8")
    block = re.search(r"<h2 id='config'>.*?<pre>(.*?)</pre>", text, re.DOTALL)
    assert block, "no configuration on the page"
    return html.unescape(block.group(1))


def test_index_config_has_no_float_noise_and_means_the_run(runs, walk_page):
    page = walk_page.read_text(encoding="utf-8")
    assert not re.search(r"\d\.\d*(0{8,}|9{8,})\d", page), "float noise on the page"
    shown = yaml.safe_load(shown_config(walk_page))
    stored = yaml.safe_load((runs["walk"] / "config.yaml").read_text())

    def compare(a, b, where):
        if isinstance(b, dict):
            assert list(a) == list(b), where
            for key in b:
                compare(a[key], b[key], f"{where}.{key}")
        elif isinstance(b, list):
            assert len(a) == len(b), where
            for k, (x, y) in enumerate(zip(a, b)):
                compare(x, y, f"{where}[{k}]")
        elif isinstance(b, float):
            assert isinstance(a, float) and a == pytest.approx(b, rel=1e-14, abs=0), where
        else:
            assert a == b, where

    compare(shown, stored, "config")
    # The rod inertia I1 = m1 l1² / 12 in decimal arithmetic (Table 1 values), as a reader writes it.
    robot = stored["robot"]
    inertia = Decimal(str(robot["m1"])) * Decimal(str(robot["l1"])) ** 2 / 12
    assert f"I1: {inertia.normalize()}\n" in shown_config(walk_page)
    # The exact stored text is one click away.
    assert (runs["walk"] / "config.yaml").resolve() in linked_files(walk_page)


# ----------------------------------------------------------------------------- damaged run files


def damage_qd_missing(f):
    del f["qd"]


def damage_torque_two_columns(f):
    torque = f["torque"][()]
    del f["torque"]
    f["torque"] = torque[:, :2]


def damage_steps_length_short(f):
    length = f["steps/length"][()]
    del f["steps/length"]
    f["steps/length"] = length[:-1]


def damage_gains_shape(f):
    del f["design/gains"]
    f["design/gains"] = np.array([1500.0, 1000.0])


def damage_q_ref_three_dimensional(f):
    time = f["time"][()]
    del f["q_ref"]
    f["q_ref"] = np.zeros((time.size, 3, 1))


def damage_metric_missing(f):
    del f["metrics/performance_index"]


def damage_metric_shape(f):
    del f["metrics/rise_time"]
    f["metrics/rise_time"] = np.zeros(2)


def damage_q_nan(f):
    f["q"][3, 0] = np.nan


def damage_hip_huge(f):
    f["hip"][3, 1] = 1e308


def damage_q_int8(f):
    q = f["q"][()]
    del f["q"]
    f["q"] = q.astype(np.int8)


def damage_time_empty(f):
    samples = f["time"].size
    for group in (f, f["stability"]):
        for ds in group.values():
            if isinstance(ds, h5py.Dataset) and ds.maxshape and ds.maxshape[0] is None and ds.shape[0] == samples:
                ds.resize(0, axis=0)


def damage_stability_two_columns(f):
    margin = f["stability/margin"][()]
    del f["stability/margin"]
    f["stability/margin"] = margin[:, :2]


def damage_boundary_layer_not_a_flag(f):
    f["stability/in_boundary_layer"][0, 0] = 0.5


@pytest.mark.parametrize(
    "damage, names",
    [
        (damage_q_nan, "/q holds NaN"),
        (damage_hip_huge, "/hip holds 1e+308"),
        (damage_q_int8, "/q is int8"),
        (damage_time_empty, "/time has 0 samples"),
        (damage_stability_two_columns, "/stability/margin"),
        (damage_boundary_layer_not_a_flag, "/stability/in_boundary_layer"),
        (damage_qd_missing, "/qd"),
        (damage_torque_two_columns, "/torque"),
        (damage_steps_length_short, "/steps/length"),
        (damage_gains_shape, "/design/gains"),
        (damage_q_ref_three_dimensional, "/q_ref"),
        (damage_metric_missing, "/metrics/performance_index"),
        (damage_metric_shape, "/metrics/rise_time"),
    ],
)
def test_a_damaged_run_file_is_refused_before_anything_is_written(runs, tmp_path, damage, names):
    damaged = Path(shutil.copytree(runs["walk"], tmp_path / "damaged"))
    good = Path(shutil.copytree(runs["pole_0.2"], tmp_path / "good"))
    with h5py.File(damaged / "result.h5", "r+") as f:
        damage(f)
    before = files_under(tmp_path)
    # Alone, with --out, and after a good run: exit 2, one line naming the file and the dataset.
    for args in ([damaged], [damaged, "--out", tmp_path / "out"], [good, damaged, "--kind", "all"]):
        line = one_line_error(invoke("plot", *args, "--dpi", DPI))
        assert str(damaged / "result.h5") in line and names in line, line
        assert files_under(tmp_path) == before
        assert not (damaged / "plots").exists() and not (good / "plots").exists()
        assert not (tmp_path / "out").exists()


def test_a_stick_interval_that_draws_too_many_figures_is_refused_before_anything_is_written(tmp_path):
    run = make_run(tmp_path, PAPER / "fig09_small_error.yaml", "simulation.duration=0.2", "expect=[]")
    out = tmp_path / "out"
    # Every 10 µs of the 0.2 s walk: 20,001 stick figures.
    args = [run, "--kind", "trajectories", "--kind", "stick", "--stick-interval", "1e-5", "--out", out]
    line = one_line_error(invoke("plot", *args, "--dpi", DPI))
    assert "--stick-interval 1e-05 s draws 2e+04 stick figures over its 0.2 s walk" in line, line
    assert f"more than {plots.MAX_STICK_FIGURES}" in line and str(run) in line
    assert not out.exists()


def test_a_movie_of_more_frames_than_the_limit_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    run = make_run(tmp_path, PAPER / "fig09_small_error.yaml", "simulation.duration=0.5", "expect=[]")
    # 0.5 s at 20 frames a second is 11 frames; the limit of a 150 s walk's 3,000 scaled down to 10.
    monkeypatch.setattr(stick, "MAX_MOVIE_FRAMES", 10)
    out = tmp_path / "out"
    line = one_line_error(
        invoke("plot", run, "--kind", "trajectories", "--kind", "animate", "--out", out, "--dpi", DPI)
    )
    assert f"{run}" in line and "--kind animate makes 11 frames of its 0.5 s walk (20 a second), more than 10" in line
    assert not out.exists()
    monkeypatch.setattr(stick, "MAX_MOVIE_FRAMES", 11)
    assert invoke("plot", run, "--kind", "animate", "--out", out, "--dpi", DPI).exit_code == 0


def test_a_run_that_diverged_towards_overflow_draws_every_kind(tmp_path):
    # Gains near the largest float are valid input: the run diverges, its last stored states are
    # on their way to overflow, and its saturation lines lie beyond any drawable axis.
    run = make_run(tmp_path, PAPER / "fig09_small_error.yaml", "controller.gains=[1e308,1e308,1e308]")
    with h5py.File(run / "result.h5") as f:
        assert f.attrs["status"] == "diverged"
    result = invoke("plot", run, "--kind", "all", "--dpi", DPI, "--out", tmp_path / "plots")
    assert result.exit_code == 0, result.output
    drawn = {p.name for p in (tmp_path / "plots").iterdir()}
    assert {f"{kind}.png" for kind in plots.RUN_KINDS if kind != "animate"} <= drawn
