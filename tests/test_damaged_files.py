"""Every reader refuses a damaged file: exit 2, one line naming the file and the dataset, nothing written.

Run files (``check``, ``plot``), sweep files (``sweep-poles --top``, ``run --from-sweep``, ``plot``) and
stability files (``plot``), each damaged in a copy of a small file written by the real writers.
"""

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import FIG09, invoke
from plot_helpers import DPI, files_under, make_run, make_sweep

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 0.2 s Fig. 9 run, a three-design sweep of 0.2 s walks and a small stability file."""
    folder = tmp_path_factory.mktemp("files")
    run = make_run(folder / "runs", FIG09, "simulation.duration=0.2")
    sweep = make_sweep(folder, "small", {"grid": {"poles.real": [-1.0, -0.5, -0.2]}})
    arguments = ["stability", FIG09, "--members", "24", "--decay-steps", "2", "--workers", "1", "--json"]
    arguments += ["--basin", "theta1,theta1_rate", "--basin-range=-40:40:3,-200:200:2", "--basin-steps", "2"]
    result = invoke(*arguments, "--out", folder / "stability")
    assert result.exit_code == 0, result.output
    return {"run": run, "sweep": sweep, "stability": Path(json.loads(result.stdout)["file"])}


def damaged_copy(source: Path, folder: Path, damage) -> Path:
    """A copy of a run directory or an HDF5 file in ``folder``, damaged by ``damage(h5py.File)``."""
    if source.is_dir():
        copy = Path(shutil.copytree(source, folder / source.name))
        file = copy / "result.h5"
    else:
        copy = file = Path(shutil.copy(source, folder / source.name))
    with h5py.File(file, "r+") as f:
        damage(f)
    return copy


def refused(result, file: Path, names: str, prefix: str = "") -> None:
    """Exit 2 and one line on stderr, naming ``file`` and the dataset (``names``), no traceback, nothing on stdout."""
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(prefix) and str(file) in lines[0] and names in lines[0], lines[0]
    assert result.stdout == "" and "Traceback" not in result.output


def replace(f, name: str, data) -> None:
    attrs = dict(f[name].attrs) if name in f else {}
    if name in f:
        del f[name]
    f[name] = data
    f[name].attrs.update({k: v for k, v in attrs.items() if k not in ("DIMENSION_LIST", "CLASS", "NAME")})


# ----------------------------------------------------------------------------- run files: check


def metric_as_text(f):
    replace(f, "metrics/lemma3_holds", np.array([b"all", b"of", b"it"]))


def metric_as_int8(f):
    replace(f, "metrics/boundary_layer", np.zeros(3, dtype=np.int8))


def config_malformed(f):
    f.attrs["config_yaml"] = "robot: [1"


def config_missing(f):
    del f.attrs["config_yaml"]


def config_not_an_experiment(f):
    f.attrs["config_yaml"] = "robot: {wheels: 4}"


@pytest.mark.parametrize(
    "damage, names",
    [
        (metric_as_text, "/metrics/lemma3_holds"),
        (metric_as_int8, "/metrics/boundary_layer"),
        (config_malformed, "config_yaml"),
        (config_missing, "config_yaml"),
        (config_not_an_experiment, "config_yaml"),
    ],
)
def test_check_refuses_a_damaged_run_file_alone_and_among_good_ones(files, tmp_path, damage, names):
    damaged = damaged_copy(files["run"], tmp_path, damage)
    for runs in ([damaged], [files["run"], damaged]):
        for json_flag in ([], ["--json"]):
            refused(invoke("check", *runs, *json_flag), damaged / "result.h5", names, "check: ")


# ----------------------------------------------------------------------------- sweep files


def status_as_text(f):
    replace(f, "status", np.array([b"completed"] * f["status"].size))


def status_out_of_range(f):
    f["status"][1] = 9


def poles_missing(f):
    del f["poles_re"]


def metric_short(f):
    replace(f, "absolute_index", f["absolute_index"][:-1])


def axis_short(f):
    replace(f, "poles.real", f["poles.real"][:-1])


def axes_not_json(f):
    f.attrs["axes"] = "[poles.real"


def axes_not_a_list_of_names(f):
    f.attrs["axes"] = json.dumps({"poles.real": 1})


SWEEP_DAMAGES = [
    (status_as_text, "/status"),
    (status_out_of_range, "/status"),
    (poles_missing, "/poles_re"),
    (metric_short, "/absolute_index"),
    (axis_short, "/poles.real"),
    (axes_not_json, "'axes'"),
    (axes_not_a_list_of_names, "'axes'"),
]


@pytest.mark.parametrize("damage, names", SWEEP_DAMAGES)
def test_every_reader_of_a_sweep_file_refuses_a_damaged_one(files, tmp_path, damage, names):
    damaged = damaged_copy(files["sweep"], tmp_path, damage)
    refused(invoke("sweep-poles", "--top", 3, damaged), damaged, names, "sweep-poles: ")
    refused(invoke("sweep-poles", "--top", 3, damaged, "--json"), damaged, names, "sweep-poles: ")
    out = tmp_path / "runs"
    refused(invoke("run", "--from-sweep", damaged, "--row", 1, "--out", out), damaged, names)
    assert not out.exists() or not any(out.iterdir())
    before = files_under(tmp_path)
    refused(invoke("plot", damaged, "--out", tmp_path / "plots", "--dpi", DPI), damaged, names, "plot: ")
    assert files_under(tmp_path) == before


def test_the_undamaged_sweep_reads_as_before(files, tmp_path):
    top = invoke("sweep-poles", "--top", 3, files["sweep"], "--json")
    assert top.exit_code == 0, top.output
    rows = json.loads(top.stdout)
    assert sorted(r["axes"]["poles.real"] for r in rows) == [-1.0, -0.5, -0.2]
    again = invoke("run", "--from-sweep", files["sweep"], "--row", 1, "--out", tmp_path / "runs", "--json")
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout)["name"] == "small-row1"


# ----------------------------------------------------------------------------- stability files


def outcome_out_of_range(f):
    f["basin_outcome"][0, 0] = 7


def outcome_misshapen(f):
    replace(f, "basin_outcome", f["basin_outcome"][:, :2])


def multipliers_as_text(f):
    replace(f, "multipliers_fit_re", np.array([b"x"] * 6))


def basin_axis_not_increasing(f):
    f["basin_x"][...] = f["basin_x"][()][::-1]


@pytest.mark.parametrize(
    "damage, names",
    [
        (outcome_out_of_range, "/basin_outcome"),
        (outcome_misshapen, "/basin_outcome"),
        (multipliers_as_text, "/multipliers_fit_re"),
        (basin_axis_not_increasing, "/basin_x"),
        (config_malformed, "config_yaml"),
        (config_missing, "config_yaml"),
    ],
)
def test_plot_refuses_a_damaged_stability_file_before_drawing_a_run(files, tmp_path, damage, names):
    damaged = damaged_copy(files["stability"], tmp_path, damage)
    run = Path(shutil.copytree(files["run"], tmp_path / "run"))
    before = files_under(tmp_path)
    refused(invoke("plot", run, damaged, "--dpi", DPI), damaged, names, "plot: ")
    assert files_under(tmp_path) == before
