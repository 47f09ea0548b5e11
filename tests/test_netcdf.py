"""The files mlflc writes open in the netCDF ecosystem as they are: xarray (h5netcdf), netCDF4 and ncdump.

Each reader's view is checked against h5py's reading of the same datasets (shapes, dimension
names, units, values), for a run file, the ``/ensemble`` group of an ensemble run and a sweep file.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import warnings

import h5py
import numpy as np
import pytest

from conftest import FIG09
from mlflc.metrics import METRICS
from mlflc.schema import COORDINATES, SERIES, STABILITY, STEPS
from plot_helpers import make_run, make_sweep

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

xr = pytest.importorskip("xarray")
netCDF4 = pytest.importorskip("netCDF4")

NCDUMP = shutil.which("ncdump")
needs_ncdump = pytest.mark.skipif(
    NCDUMP is None, reason="ncdump is not installed (Debian package netcdf-bin; .ci/run installs it)"
)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A 1.2 s Fig. 9 walk: 1,201 samples and two touchdowns."""
    return make_run(tmp_path_factory.mktemp("runs"), FIG09, "simulation.duration=1.2", "expect=[]") / "result.h5"


@pytest.fixture(scope="module")
def ensemble_file(tmp_path_factory):
    """An ensemble of four perturbed starts of a 0.6 s walk (member 0's series stored)."""
    out = tmp_path_factory.mktemp("ensemble")
    vary = 'ensemble.vary={robot.m2: {relative_std: 0.1}, "controller.gains[0]": {uniform: [1000, 2000]}}'
    return make_run(out, FIG09, "simulation.duration=0.6", "ensemble.members=4", vary, "expect=[]") / "result.h5"


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    """A 2 x 2 grid of 0.2 s walks, as ``mlflc sweep-poles`` writes it."""
    grid = {"grid": {"poles.real": [-1.0, -0.5], "poles.pairs[0].re": [-6.0, -5.0]}}
    return make_sweep(tmp_path_factory.mktemp("sweep"), "netcdf_grid", grid)


def open_quietly(path, **options):
    """``xarray.open_dataset`` with the h5netcdf engine and nothing else, failing on any warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return xr.open_dataset(path, engine="h5netcdf", **options).load()


def strings(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def assert_same_variables(ds, group: h5py.Group, names) -> None:
    """Every named variable of ``ds`` has the h5py dataset's shape, units and values."""
    for name in names:
        stored = group[name]
        assert ds[name].shape == stored.shape, name
        assert ds[name].attrs["units"] == stored.attrs["units"], name
        np.testing.assert_array_equal(ds[name].values, stored[()], err_msg=name)


# ----------------------------------------------------------------------------- xarray


def test_xarray_reads_the_series_as_a_tidy_dataset(run_file):
    ds = open_quietly(run_file)
    assert set(ds.coords) == {"time", "link", "motor", "xy"}
    assert set(ds.indexes) == {"time", "link", "motor", "xy"}
    assert set(ds.data_vars) == set(SERIES)
    for name, variable in SERIES.items():
        dims, long_name = variable.dims, variable.long_name
        assert ds[name].dims == dims and ds[name].attrs["long_name"] == long_name, name
    with h5py.File(run_file) as f:
        assert_same_variables(ds, f, SERIES)
        # Seconds stay seconds: no reader decodes the time axis into dates or durations.
        assert ds["time"].dtype == np.float64 and ds["time"].attrs["units"] == "s"
        np.testing.assert_array_equal(ds["time"].values, f["time"][()])
        for name in ("link", "motor", "xy"):
            assert list(ds[name].values) == strings(f[name][()])
        assert {key: ds.attrs[key] for key in ("status", "config_sha256")} == {
            key: f.attrs[key] for key in ("status", "config_sha256")
        }
        # Labels select what positions do.
        np.testing.assert_array_equal(ds["q"].sel(link="torso").values, f["q"][:, 1])
        np.testing.assert_array_equal(ds["torque"].sel(motor="hip_swing").values, f["torque"][:, 2])
        np.testing.assert_array_equal(ds["hip"].sel(xy="y").values, f["hip"][:, 1])
    # 1.2 s at dt = 1e-4 s, a sample every 10 steps, and the initial one.
    assert ds.sizes["time"] == 1201 and ds["time"].values[-1] == pytest.approx(1.2)


def test_xarray_reads_the_steps_and_stability_groups(run_file):
    steps = open_quietly(run_file, group="steps")
    assert set(steps.coords) == {"step", "state"}
    assert list(steps["state"].values) == list(COORDINATES["state"])
    assert set(steps.data_vars) == set(STEPS)
    assert steps["state_after"].dims == ("step", "state") and steps["hip_height"].dims == ("step",)
    with h5py.File(run_file) as f:
        assert steps.sizes["step"] == int(f["metrics/steps"][()]) >= 2
        np.testing.assert_array_equal(steps["step"].values, np.arange(steps.sizes["step"]))
        assert_same_variables(steps, f["steps"], STEPS)
        assert "stability" in f
        stability = open_quietly(run_file, group="stability")
        assert set(stability.data_vars) == set(STABILITY)
        for name, variable in STABILITY.items():
            assert stability[name].dims == variable.dims, name
        assert stability.sizes["time"] == f["time"].shape[0]
        assert_same_variables(stability, f["stability"], STABILITY)
    # As a tree, the group inherits the root's coordinates.
    tree = xr.open_datatree(run_file, engine="h5netcdf")
    np.testing.assert_array_equal(tree["stability"].to_dataset()["time"].values, tree.to_dataset()["time"].values)


def test_xarray_reads_the_metrics_group(run_file):
    metrics = open_quietly(run_file, group="metrics")
    with h5py.File(run_file) as f:
        for metric in METRICS:
            assert metrics[metric.name].attrs["units"] == metric.unit, metric.name
            assert metrics[metric.name].dims == ((metric.shape,) if metric.is_vector else ()), metric.name
        assert_same_variables(metrics, f["metrics"], [m.name for m in METRICS])


def test_xarray_reads_the_ensemble_group(ensemble_file):
    ensemble = open_quietly(ensemble_file, group="ensemble")
    root_metrics = open_quietly(ensemble_file, group="metrics")
    summary = open_quietly(ensemble_file, group="ensemble/summary")
    assert ensemble.sizes["member"] == 4 and list(ensemble["member"].values) == [0, 1, 2, 3]
    assert ensemble.attrs["members"] == 4
    assert ensemble["initial_offset_deg"].dims == ("member", "link")
    meanings = dict(
        zip(ensemble["status"].attrs["flag_values"].tolist(), ensemble["status"].attrs["flag_meanings"].split())
    )
    assert [meanings[s] for s in ensemble["status"].values.tolist()] == ["completed"] * 4
    for metric in METRICS:
        dims = ("member", metric.shape) if metric.is_vector else ("member",)
        assert ensemble[metric.name].dims == dims, metric.name
        assert summary[metric.name].dims == ("statistic", *dims[1:]), metric.name
    # Member 0 is the run whose series and metrics the file stores.
    for name in ("performance_index", "rms_error_deg", "steps", "distance"):
        np.testing.assert_array_equal(ensemble[name].sel(member=0).values, root_metrics[name].values, err_msg=name)
    with h5py.File(ensemble_file) as f:
        assert_same_variables(ensemble, f["ensemble"], [m.name for m in METRICS] + ["initial_offset_deg"])
        assert strings(ensemble["reason"].values) == strings(f["ensemble/reason"][()])
        assert list(ensemble["statistic"].values) == strings(f["ensemble/statistic"][()])
        assert_same_variables(summary, f["ensemble/summary"], [m.name for m in METRICS])
        varied = open_quietly(ensemble_file, group="ensemble/varied")
        assert sorted(varied.data_vars) == ["controller.gains[0]", "robot.m2"]
        assert varied["robot.m2"].dims == ("member",) and varied["robot.m2"].values[0] == 49.0
        assert_same_variables(varied, f["ensemble/varied"], ["robot.m2", "controller.gains[0]"])
    # As a tree, the summary inherits the statistic and member coordinates of /ensemble.
    tree = xr.open_datatree(ensemble_file, engine="h5netcdf")
    inherited = tree["ensemble/summary"].to_dataset()
    assert list(inherited["statistic"].values) == list(ensemble["statistic"].values)
    np.testing.assert_array_equal(inherited["steps"].sel(statistic="max").values, ensemble["steps"].max().values)


def test_xarray_reads_a_sweep_file_by_design(sweep_file):
    ds = open_quietly(sweep_file)
    assert set(ds.coords) == {"design", "link", "motor", "pole"}
    assert ds.sizes["design"] == 4 and list(ds["design"].values) == [0, 1, 2, 3]
    for metric in METRICS:
        dims = ("design", metric.shape) if metric.is_vector else ("design",)
        assert ds[metric.name].dims == dims and ds[metric.name].attrs["units"] == metric.unit, metric.name
    assert ds["poles_re"].dims == ("design", "pole")
    with h5py.File(sweep_file) as f:
        assert ds.attrs["kind"] == f.attrs["kind"] == "mlflc-sweep"
        assert_same_variables(ds, f, [m.name for m in METRICS] + ["poles_re", "poles_im", "poles.real"])
        np.testing.assert_array_equal(ds["status"].values, f["status"][()])
        assert strings(ds["message"].values) == strings(f["message"][()])
    # The grid's own values, in row-major order of the spec's axes.
    assert sorted(zip(ds["poles.real"].values, ds["poles.pairs[0].re"].values)) == [
        (-1.0, -6.0),
        (-1.0, -5.0),
        (-0.5, -6.0),
        (-0.5, -5.0),
    ]
    assert set(ds["status"].values) == {0}  # every 0.2 s walk completes


# ----------------------------------------------------------------------------- netCDF4


def netcdf_variables(group, prefix=""):
    """Every variable of a netCDF4 group and its subgroups, by path."""
    found = {prefix + name: v for name, v in group.variables.items()}
    for name, child in group.groups.items():
        found.update(netcdf_variables(child, f"{prefix}{name}/"))
    return found


def assert_every_variable_described(nc, h5: h5py.File) -> None:
    """netCDF4 sees the variables h5py sees, each with a long name, and with their units every
    number that is neither a coordinate nor a flag (CF: flags and text have none)."""
    stored = []
    h5.visititems(lambda name, obj: stored.append(name) if isinstance(obj, h5py.Dataset) else None)
    variables = netcdf_variables(nc)
    assert set(variables) == set(stored)
    for path, variable in variables.items():
        attributes = variable.ncattrs()
        assert "long_name" in attributes, path
        is_number = np.dtype(variable.dtype).kind in "fiu"
        if is_number and variable.name not in variable.dimensions and "flag_values" not in attributes:
            assert variable.getncattr("units") == h5[path].attrs["units"], path


def test_netcdf4_reads_the_run_file(run_file):
    with netCDF4.Dataset(run_file) as nc, h5py.File(run_file) as f:
        nc.set_auto_mask(False)
        assert {"steps", "design", "metrics", "stability"} <= set(nc.groups)
        assert nc.dimensions["time"].isunlimited() and len(nc.dimensions["time"]) == f["time"].shape[0]
        for name, variable in SERIES.items():
            dims, units = variable.dims, variable.units
            assert nc[name].dimensions == dims and nc[name].units == units, name
            np.testing.assert_array_equal(nc[name][:], f[name][()], err_msg=name)
        assert list(nc["link"][:]) == strings(f["link"][()])
        steps = nc.groups["steps"]
        assert steps["state_after"].dimensions == ("step", "state")
        np.testing.assert_array_equal(steps["length"][:], f["steps/length"][()])
        assert nc.groups["stability"]["margin"].dimensions == ("time", "link")
        assert nc.getncattr("status") == f.attrs["status"]
        assert_every_variable_described(nc, f)


def test_netcdf4_reads_the_ensemble_and_sweep_files(ensemble_file, sweep_file):
    with netCDF4.Dataset(ensemble_file) as nc, h5py.File(ensemble_file) as f:
        nc.set_auto_mask(False)
        ensemble = nc.groups["ensemble"]
        assert set(ensemble.groups) == {"summary", "varied"} and len(ensemble.dimensions["member"]) == 4
        assert ensemble["peak_torque"].dimensions == ("member", "motor")
        np.testing.assert_array_equal(ensemble["rms_error_deg"][:], f["ensemble/rms_error_deg"][()])
        assert ensemble.groups["summary"]["steps"].dimensions == ("statistic",)
        assert_every_variable_described(nc, f)
    with netCDF4.Dataset(sweep_file) as nc, h5py.File(sweep_file) as f:
        nc.set_auto_mask(False)
        assert len(nc.dimensions["design"]) == 4
        assert nc["rms_error_deg"].dimensions == ("design", "link") and nc["rms_error_deg"].units == "deg"
        np.testing.assert_array_equal(nc["performance_index"][:], f["performance_index"][()])
        np.testing.assert_array_equal(nc["poles.pairs[0].re"][:], f["poles.pairs[0].re"][()])
        assert_every_variable_described(nc, f)


# ----------------------------------------------------------------------------- ncdump


def ncdump_header(path) -> str:
    proc = subprocess.run([NCDUMP, "-h", str(path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def declared(header: str, name: str, dims) -> bool:
    """Whether the CDL header declares ``name(dims)`` (ncdump escapes brackets in names)."""
    cdl_name = re.escape(name.replace("[", "\\[").replace("]", "\\]"))
    return re.search(rf"^\s*\w+ {cdl_name}\({', '.join(dims)}\) ;$", header, re.MULTILINE) is not None


@needs_ncdump
def test_ncdump_lists_the_run_file(run_file):
    header = ncdump_header(run_file)
    assert "time = UNLIMITED ;" in header
    for layout in (SERIES, STABILITY, STEPS):
        for name, variable in layout.items():
            assert declared(header, name, variable.dims), name
    for group in ("design", "metrics", "stability", "steps"):
        assert re.search(rf"^group: {group} {{$", header, re.MULTILINE), group


@needs_ncdump
def test_ncdump_lists_the_ensemble_and_sweep_files(ensemble_file, sweep_file):
    header = ncdump_header(ensemble_file)
    assert re.search(r"^group: ensemble {$", header, re.MULTILINE)
    assert re.search(r"^\s+group: summary {$", header, re.MULTILINE)
    for metric in METRICS:
        dims = ("member", metric.shape) if metric.is_vector else ("member",)
        assert declared(header, metric.name, dims), metric.name
    header = ncdump_header(sweep_file)
    assert "design = 4 ;" in header
    for name in ("poles.real", "poles.pairs[0].re", "performance_index"):
        assert declared(header, name, ("design",)), name
    assert declared(header, "poles_re", ("design", "pole")) and declared(header, "max_error_deg", ("design", "link"))
