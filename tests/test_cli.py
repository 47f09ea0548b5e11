"""The command line: the run-directory contract, JSON, batches, exit codes and every bad input."""

import json
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from conftest import FIG09 as FIG09_PATH
from conftest import PAPER, VARYING, invoke
from mlflc import design
from mlflc.cli import app
from mlflc.config import load_config
from mlflc.metrics import METRICS
from mlflc.provenance import PACKAGES, package_versions
from mlflc.schema import COORDINATES, DESIGN, SERIES, STEPS

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

FIG09 = str(FIG09_PATH)
runner = CliRunner()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    result = invoke("run", FIG09, "simulation.duration=1.2", "expect=[]", "--out", out, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), out


def test_run_writes_the_documented_layout(short_run):
    summary, out = short_run
    run_dir = Path(summary["run_dir"])
    assert run_dir.parent == out and run_dir.name.startswith("fig09_small_error-")
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml", "meta.json", "result.h5"]
    with h5py.File(run_dir / "result.h5") as f:
        for key in ("mlflc_version", "created_utc", "config_yaml", "config_sha256", "status", "Conventions"):
            assert key in f.attrs
        assert f.attrs["status"] == "completed"
        n = f["time"].shape[0]
        assert f["time"].attrs["units"] == "s" and f["time"].is_scale
        for name, variable in SERIES.items():
            dims, units = variable.dims, variable.units
            ds = f[name]
            assert ds.attrs["units"] == units and ds.attrs["long_name"]
            assert ds.shape == (n, len(COORDINATES[dims[1]]))
            assert ds.dims[0][0] == f["time"] and ds.dims[1][0] == f[dims[1]]
        for name, variable in STEPS.items():
            assert f["steps"][name].attrs["units"] == variable.units
            assert f["steps"][name].shape == (
                summary["metrics"]["steps"],
                *(len(COORDINATES[d]) for d in variable.dims[1:]),
            )
            assert f["steps"][name].dims[0][0] == f["steps/step"]
        for name, variable in DESIGN.items():
            dims, units = variable.dims, variable.units
            assert f["design"][name].attrs["units"] == units
            assert [f["design"][name].dims[axis][0].name.rsplit("/", 1)[-1] for axis in range(len(dims))] == list(dims)
        assert f["design/scaling_factors"].shape == (3, 6)
        np.testing.assert_allclose(
            f["design/scaling_factors"][()], design.scaling_factors(design.PAPER_DESIGNS["fig09_small_error"])
        )
        for metric in METRICS:
            ds = f["metrics"][metric.name]
            assert ds.attrs["units"] == metric.unit
            assert ds.shape == ((3,) if metric.is_vector else ())
        assert f["metrics/performance_index"][()] == pytest.approx(summary["metrics"]["performance_index"])
        # Every variable has units and a long name, and every axis a dimension scale.
        variables = []
        f.visititems(lambda name, obj: variables.append(obj) if isinstance(obj, h5py.Dataset) else None)
        for ds in variables:
            assert "long_name" in ds.attrs, ds.name
            assert ds.is_scale or "units" in ds.attrs, ds.name
            assert ds.is_scale or all(len(ds.dims[axis]) == 1 for axis in range(ds.ndim)), ds.name
        # record_every = 10 thins the series: 1.2 s / 1e-4 / 10 + the initial sample.
        assert n == 1201
        resolved = yaml.safe_load(f.attrs["config_yaml"])
        assert resolved["simulation"]["duration"] == 1.2
    assert (run_dir / "config.yaml").read_text() == h5py.File(run_dir / "result.h5").attrs["config_yaml"]
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "completed" and "numpy" in meta["packages"] and meta["argv"]
    assert set(summary) == {"name", "status", "reason", "run_dir", "metrics"} and summary["reason"] == ""


def test_a_short_run_writes_a_small_file(tmp_path):
    # HDF5 allocates whole chunks; chunks of the default length made a 0.01 s walk's file 5.3 MB
    result = invoke("run", FIG09, "simulation.duration=0.01", "expect=[]", "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    path = Path(json.loads(result.stdout)["run_dir"]) / "result.h5"
    assert path.stat().st_size < 200_000
    with h5py.File(path) as f:
        assert f["time"].shape == (11,) and f["time"][-1] == pytest.approx(0.01)
        assert np.isfinite(f["q"][()]).all()


def test_recorded_versions_are_those_of_the_installed_distributions(monkeypatch):
    # h5py (imported here) gives its __version__, typer (taken out) is looked up; the
    # distributions' metadata is the reference for both.
    monkeypatch.delitem(sys.modules, "typer", raising=False)
    versions = package_versions()
    for name in PACKAGES:
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed = None
        assert versions[name] == installed, name
    assert versions["h5py"] is not None and versions["typer"] is not None


def test_resolved_config_reruns_identically(short_run, tmp_path):
    summary, _ = short_run
    again = load_config(Path(summary["run_dir"]) / "config.yaml")
    original = load_config(FIG09, ["simulation.duration=1.2", "expect=[]"])
    assert again.sha256() == original.sha256()


def test_pole_override_reaches_the_design(tmp_path):
    result = invoke(
        "run",
        FIG09,
        "simulation.duration=0.05",
        "controller.poles=[-1,-6+5j,-6-5j,6+5j,6-5j]",
        "--out",
        tmp_path,
        "--json",
    )
    assert result.exit_code == 0, result.output
    with h5py.File(Path(json.loads(result.stdout)["run_dir"]) / "result.h5") as f:
        np.testing.assert_allclose(f["design/poles_re"][()], [-1, -6, -6, 6, 6])
        np.testing.assert_allclose(f["design/poles_im"][()], [0, 5, -5, 5, -5])


def test_fall_exits_3_and_still_writes(tmp_path):
    result = invoke("run", FIG09, "controller.gains=[0,0,0]", "expect=[]", "--out", tmp_path, "--json")
    assert result.exit_code == 3
    summary = json.loads(result.stdout)
    assert summary["status"] == "fell"
    with h5py.File(Path(summary["run_dir"]) / "result.h5") as f:
        assert f.attrs["status"] == "fell"


def test_batch_folder_prints_one_list_and_the_worst_code(tmp_path):
    batch = tmp_path / "batch"
    batch.mkdir()
    (batch / "a.yaml").write_text("simulation: {duration: 0.05}\n")
    (batch / "b.yaml").write_text(
        "simulation: {duration: 1.0}\ncontroller: {gains: [0, 0, 0], poles: [-1, -2, -3, -4, -5]}\n"
    )
    result = invoke("run", batch, "--out", tmp_path / "runs", "--json")
    rows = json.loads(result.stdout)
    assert [r["name"] for r in rows] == ["a", "b"]
    assert [r["status"] for r in rows] == ["completed", "fell"]
    assert result.exit_code == 3
    table = invoke("run", batch, "--out", tmp_path / "runs")
    assert "a " in table.stderr and "fell" in table.stderr


BAD_CASES = {
    "schedule T_m": (
        "gait:\n  schedule:\n    - {from: 0, theta_m_deg: 30, T_m: 0.5}\n    - {from: 4, theta_m_deg: 15, T_m: 0}\n",
        "gait.schedule[1].T_m: must be > 0",
    ),
    "unknown key": (
        "controller: {gainz: [1, 2, 3]}\n",
        "line 1: controller.gainz: unknown key (did you mean 'gains'?)",
    ),
    "unknown nested key": (
        "simulation:\n  dt: 1.0e-4\n  durration: 2\n",
        "line 3: simulation.durration: unknown key (did you mean 'duration'?)",
    ),
    "unknown key of a segment": (
        "gait:\n  schedule:\n    - {frm: 0, theta_m_deg: 30, T_m: 0.5}\n",
        "line 3: gait.schedule[0].frm: unknown key (did you mean 'from'?)",
    ),
    "unknown key of a disturbance": (
        "disturbances:\n  - {type: payload, mass_kg: 2}\n  - {type: push, start: 1, force: 3, durtion: 0.1}\n",
        "line 3: disturbances[1].durtion: unknown key (did you mean 'duration'?)",
    ),
    "unknown key like none": ("robot: {zzz: 1}\n", "line 1: robot.zzz: unknown key\n"),
    "yaml syntax": ("controller:\n  gains: [1, 2\nsimulation: {}\n", "YAML syntax error at line"),
    "not conjugate": (
        'controller: {poles: [-1, "-6+5j", "-6-4j", "6+5j", "6-5j"]}\n',
        "controller.poles: complex pole",
    ),
    "pole count": ("controller: {poles: [-1, -2]}\n", "controller.poles: five poles are needed"),
    "pole text": ('controller: {poles: [-1, "abc", -3, -4, -5]}\n', "controller.poles[1]"),
    "period grid": ("simulation: {dt: 1.0e-4, control_period: 2.5e-4}\n", "whole multiple of dt"),
    "disturbance type": ("disturbances: [{type: earthquake}]\n", "disturbances[0]: type must be one of"),
    "disturbance field": (
        "disturbances: [{type: touchdown_force, mass_kg: -3}]\n",
        "disturbances[0].mass_kg: must be > 0",
    ),
    "gains length": ("controller: {gains: [1, 2]}\n", "controller.gains: must have 3 items"),
    "not a mapping": ("- 1\n- 2\n", "must be a mapping"),
    "number type": ("simulation: {duration: soon}\n", "simulation.duration: must be a number"),
    "both designs": (
        "controller: {poles: [-1, -2, -3, -4, -5], scaling_factors: [[1,1,1,1,1,1],[1,1,1,1,1,1],[1,1,1,1,1,1]]}\n",
        "either poles or scaling_factors",
    ),
    "pole pair": ("controller: {poles: [[-1, 0], [-6, 5], [-6, -5], [6, 5], [6, -4]]}\n", "conjugate"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_files_give_one_clear_message_and_exit_2(case, tmp_path):
    text, expected = BAD_CASES[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "runs"
    result = invoke("run", path, "--out", out)
    assert result.exit_code == 2
    assert str(path) in result.stderr and expected in result.stderr, result.stderr
    assert "Traceback" not in result.output
    assert not out.exists()
    assert invoke("validate", path).exit_code == 2


@pytest.mark.parametrize(
    "override, expected",
    [
        (
            "controller.gainz=[1,2,3]",
            "override 'controller.gainz=[1,2,3]': controller.gainz: unknown key (did you mean 'gains'?)",
        ),
        ("simulation.duration=[1,", "override 'simulation.duration=[1,': value is not valid YAML"),
        ("simulation..duration=1", "malformed key"),
        ("disturbances[3].mass_kg=2", "index [3] does not exist"),
        ("gait.schedule[0].T_m=-1", "gait.schedule[0].T_m: must be > 0"),
        ("controller.poles=[-1,abc,-3,-4,-5]", "override 'controller.poles=[-1,abc,-3,-4,-5]': controller.poles[1]"),
    ],
)
def test_bad_overrides_exit_2(override, expected, tmp_path):
    result = invoke("run", FIG09, override, "--out", tmp_path / "runs")
    assert result.exit_code == 2
    assert expected in result.stderr and FIG09 in result.stderr, result.stderr
    assert not (tmp_path / "runs").exists()


def test_a_file_whose_name_has_an_equals_sign_is_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(FIG09, "speed=fast.yaml")
    absolute = str(tmp_path / "speed=fast.yaml")
    for args in (
        [absolute],
        ["./speed=fast.yaml"],
        ["speed=fast.yaml"],
        ["--", "speed=fast.yaml"],
        [absolute, "simulation.duration=1"],
    ):
        result = invoke("validate", "--json", *args)
        assert result.exit_code == 0, (args, result.output)
        assert json.loads(result.stdout)["file"].endswith("speed=fast.yaml"), args
    both = invoke("validate", FIG09, absolute, "--json")
    assert both.exit_code == 0 and [report["valid"] for report in json.loads(both.stdout)] == [True, True]
    # Missing: a path (its key would have a /) or after --, never an override.
    for args, missing in (([str(tmp_path / "nope=x.yaml")], tmp_path / "nope=x.yaml"), (["--", "a.b=1"], "a.b=1")):
        result = invoke("validate", *args)
        assert result.exit_code == 2 and result.stderr == f"{missing}: no such file\n", result.stderr
    # Overrides before --, the file after it; the other commands that take experiment files.
    ran = invoke("run", "simulation.duration=0.05", "expect=[]", "--out", "runs", "--json", "--", "speed=fast.yaml")
    assert ran.exit_code == 0, ran.output
    assert json.loads(ran.stdout)["metrics"]["wall_time"] > 0
    exported = invoke("export", absolute, "--out", "exported")
    assert exported.exit_code == 0, exported.output
    stability = invoke("stability", "./speed=fast.yaml", "--members", 1, "--out", "stability")
    assert stability.exit_code == 2 and "--members must be a whole number >= 24" in stability.output


def test_missing_file_and_empty_folder(tmp_path):
    result = invoke("run", tmp_path / "nope.yaml", "--out", tmp_path / "runs")
    assert result.exit_code == 2 and "nope.yaml: no such file" in result.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    assert invoke("run", empty).exit_code == 2


def test_one_bad_file_in_a_batch_runs_nothing(tmp_path):
    batch = tmp_path / "batch"
    batch.mkdir()
    (batch / "good.yaml").write_text("simulation: {duration: 0.05}\n")
    (batch / "bad.yaml").write_text("simulation: {duration: -1}\n")
    result = invoke("run", batch, "--out", tmp_path / "runs")
    assert result.exit_code == 2 and "bad.yaml: simulation.duration: must be > 0" in result.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "command",
    [
        ["run", FIG09, "simulation.duration=0.05", "expect=[]"],
        ["sweep-poles", PAPER.parent / "sweeps" / "poles_grid.yaml"],
        ["reproduce"],
        ["stability", FIG09],
    ],
    ids=lambda command: command[0],
)
def test_a_worker_count_beyond_the_limit_is_refused_before_any_work(command, tmp_path):
    result = invoke(*command, "--workers", 100_000, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "--workers" in result.output and "256" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("junit", ["folder", ""])
def test_a_junit_path_that_is_a_folder_is_refused_before_the_run(junit, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder").mkdir()
    result = invoke("run", FIG09, "simulation.duration=0.05", "expect=[]", "--junit", junit, "--out", "runs")
    assert result.exit_code == 2, result.output
    assert result.stderr == f"run: --junit {Path(junit)}: is a folder, not a file\n"
    assert not (tmp_path / "runs").exists()


def test_validate_accepts_the_shipped_configs():
    result = invoke("validate", PAPER, VARYING)
    assert result.exit_code == 0, result.stderr
    assert result.stderr.count("ok: ") == 7


def test_design_json_matches_the_module():
    result = invoke("design", "--poles", "-0.1794,-6+5j,-6-5j,6+5j,6-5j", "--json")
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    poles = design.PAPER_DESIGNS["fig09_small_error"]
    np.testing.assert_allclose(data["char_poly"], design.characteristic_polynomial(poles))
    np.testing.assert_allclose(data["scaling_factors"], design.scaling_factors(poles))
    assert data["rhp_poles"] == ["6+5j", "6-5j"]
    text = invoke("design", "--poles", "-0.1794,-6+5j,-6-5j,6+5j,6-5j")
    assert "right-half-plane" in text.stderr and "S3" in text.stdout


@pytest.mark.parametrize("poles", ["-1,-2", "-1,-6+5j,-6-4j,6+5j,6-5j", "-1,x,-3,-4,-5"])
def test_design_rejects_bad_poles(poles):
    result = invoke("design", "--poles", poles)
    assert result.exit_code == 2 and result.stderr.startswith("design: --poles:")


def test_real_entry_point_has_no_traceback(tmp_path):
    """The installed console script: bad input is one line on stderr, exit 2, no traceback."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("simulation: {duration: 0}\n")
    exe = Path(sys.executable).with_name("mlflc")
    proc = subprocess.run(
        [str(exe), "run", str(bad), "--out", str(tmp_path / "runs")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "NO_COLOR": "1"},
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"{bad}: simulation.duration: must be > 0"
    help_proc = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert help_proc.returncode == 0 and "validate" in help_proc.stdout


def test_an_interrupted_write_leaves_nothing_that_looks_finished(tmp_path, monkeypatch):
    """If writing fails half-way (disk full, Ctrl-C), neither result.h5 nor the run directory remain."""
    from mlflc import results

    def explode(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(results, "write_metrics", explode)
    out = tmp_path / "runs"
    result = runner.invoke(app, ["run", FIG09, "simulation.duration=0.05", "--out", str(out)])
    assert result.exit_code != 0  # click reports the interrupt as "Aborted!"
    assert out.exists() and list(out.iterdir()) == []


# ----------------------------------------------------------------------------- several runs of one experiment


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Two runs of the same short Fig. 9 walk into one folder, one after the other."""
    out = tmp_path_factory.mktemp("two-runs")
    run_dirs = []
    for _ in range(2):
        result = invoke("-q", "run", FIG09, "simulation.duration=0.05", "expect=[]", "--out", out)
        assert result.exit_code == 0, result.output
        run_dirs.append(Path(result.stdout.strip()))
    return out, run_dirs


def test_run_points_latest_at_the_newest_run_where_the_runs_glob_does_not_see_it(two_runs):
    out, run_dirs = two_runs
    link = out / "latest-fig09_small_error"
    assert link.is_symlink() and os.readlink(link) == run_dirs[1].name  # relative: the folder can be moved
    assert link.resolve() == run_dirs[1].resolve()
    assert sorted(out.glob("fig09_small_error-*")) == sorted(run_dirs)
    assert not list(out.glob(".*"))  # no temporary link left behind


def test_a_latest_name_that_is_not_a_link_is_left_alone(tmp_path):
    keep = tmp_path / "latest-fig09_small_error"
    keep.mkdir()
    (keep / "notes.txt").write_text("mine")
    result = invoke("run", FIG09, "simulation.duration=0.05", "expect=[]", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert "warning: run:" in result.stderr and str(keep) in result.stderr
    assert keep.is_dir() and not keep.is_symlink() and (keep / "notes.txt").read_text() == "mine"
    assert Path(result.stdout.strip()).is_dir()


def test_check_takes_several_runs_and_the_latest_link(two_runs):
    out, run_dirs = two_runs
    several = invoke("check", *run_dirs, "--json")
    assert several.exit_code == 0, several.output
    reports = json.loads(several.stdout)
    assert [r["run"] for r in reports] == [str(d) for d in run_dirs]
    one = invoke("check", out / "latest-fig09_small_error", "--json")
    assert one.exit_code == 0, one.output
    assert json.loads(one.stdout) == {**reports[1], "run": str(out / "latest-fig09_small_error")}
    table = invoke("check", *run_dirs)
    assert table.exit_code == 0 and table.stdout.count("condition holds") == 2
    assert all(str(d) in table.stdout for d in run_dirs)


def test_plotting_several_runs_shows_progress_on_stderr_in_a_pipe(two_runs, tmp_path):
    out, run_dirs = two_runs
    drawn = invoke("plot", *run_dirs, "--kind", "steps", "--dpi", 30, "--out", tmp_path / "a")
    assert drawn.exit_code == 0, drawn.output
    lines = drawn.stderr.splitlines()
    assert lines[0].startswith("plot: 2 files on "), drawn.stderr
    assert any(line.startswith("plot: 2/2 files (100%)") for line in lines), drawn.stderr
    assert (
        "files" not in invoke("-q", "plot", *run_dirs, "--kind", "steps", "--dpi", 30, "--out", tmp_path / "b").stderr
    )
    # A link and the run it points at are one run.
    twice = invoke("plot", run_dirs[1], out / "latest-fig09_small_error", "--out", tmp_path / "c")
    assert twice.exit_code == 2 and "the same run is given twice" in twice.stderr
