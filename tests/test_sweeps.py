"""Sweeps: spec expansion, the sweep file, reliability, executors and reading the results.

Walks are short (0.3–0.4 s) and sweeps small, with two local workers; the Dask test uses a
LocalCluster on 127.0.0.1.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import mlflc
from conftest import FIG09 as FIG09_PATH
from mlflc import plots
from mlflc import sweep as sweeps
from mlflc.batch import make_executor
from mlflc.batch.variants import VariantRunner, run_batch
from mlflc.cli import app
from mlflc.config import ConfigError
from mlflc.design import PAPER_DESIGNS
from mlflc.status import RunStatus
from mlflc.storage import utc_now
from mlflc.sweep import store
from mlflc.sweep.axes import apply_assignment

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

FIG09 = str(FIG09_PATH)
# Columns that depend on the machine's speed, not on the design.
TIMING = {"wall_time", "steps_per_second"}
RESULT_COLUMNS = (
    "performance_index",
    "steps",
    "distance",
    "mean_speed",
    "energy",
    "rms_error_deg",
    "max_error_deg",
    "rise_time",
    "peak_torque",
    "rk4_steps",
    "t_end",
    "poles_re",
    "poles_im",
    "status",
)


def write_spec(folder: Path, spec: dict, name="spec.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def small_spec(**changes) -> dict:
    spec = {
        "name": "small",
        "base": FIG09,
        "overrides": {"simulation.duration": 0.4},
        "grid": {"poles.pairs[0].re": [-6, -3], "poles.pairs[1].re": [3, 6], "poles.real": [-1.0, -0.1794]},
        "designs": ["fig07_large_error", "fig09_small_error"],
    }
    spec.update(changes)
    return spec


def invoke(*args, env=None):
    return CliRunner().invoke(app, [str(a) for a in args], env=env)


def columns(path, names=RESULT_COLUMNS):
    with h5py.File(path, "r") as f:
        return {name: f[name][:] for name in names}


# ----------------------------------------------------------------------------- expansion


def test_grid_rows_named_designs_first_and_pairs_stay_pairs(tmp_path):
    spec = write_spec(
        tmp_path,
        {
            "base": FIG09,
            "grid": {
                "poles.real": "linspace(-1, -0.2, 3)",
                "poles.pairs[1].im": [4, 6],
                "controller.gains[0]": "range(1000, 2000, 500)",
            },
            "designs": ["table2_pole_1.0"],
        },
    )
    plan = sweeps.load_spec(spec)
    assert plan.n_rows == 1 + 3 * 2 * 2 and plan.grid_shape == (3, 2, 2)
    # Row 0 is the named design with its own poles; its axis values are read back from it.
    assert plan.experiment(0).controller.poles == list(PAPER_DESIGNS["table2_pole_1.0"])
    assert [plan.axis_values[a.key][0] for a in plan.axes] == [-1.0, 5.0, 1500.0]
    # C order, the last axis fastest.
    assert plan.assignment(1) == [("poles.real", -1.0), ("poles.pairs[1].im", 4), ("controller.gains[0]", 1000)]
    assert plan.assignment(2)[2] == ("controller.gains[0]", 1500)
    assert plan.assignment(3)[1:] == [("poles.pairs[1].im", 6), ("controller.gains[0]", 1000)]
    assert plan.assignment(12) == [("poles.real", -0.2), ("poles.pairs[1].im", 6), ("controller.gains[0]", 1500)]
    experiment = plan.experiment(3)
    assert experiment.controller.poles == [-1.0, -6 + 5j, -6 - 5j, 6 + 6j, 6 - 6j]
    assert experiment.controller.gains == [1000.0, 1000.0, 1500.0]
    assert plan.experiment(7).controller.poles[0] == pytest.approx(-0.6)


def test_pair_members_move_together_wherever_the_conjugate_is(tmp_path):
    base = {"controller": {"poles": ["-6-5j", -0.3, "2+1j", "-6+5j", "2-1j"]}, "simulation": {"duration": 0.3}}
    plan = sweeps.load_spec(
        write_spec(
            tmp_path,
            {"base": base, "grid": {"poles.pairs[0].re": [-4], "poles.pairs[0].im": [3], "poles.pairs[1].re": [1.5]}},
        )
    )
    assert plan.experiment(0).controller.poles == [-4 - 3j, -0.3, 1.5 + 1j, -4 + 3j, 1.5 - 1j]


def test_range_and_linspace_forms(tmp_path):
    plan = sweeps.load_spec(
        write_spec(
            tmp_path,
            {
                "base": FIG09,
                "grid": {
                    "simulation.touchdown_fraction": "range(0.1, 0.4, 0.1)",
                    "controller.gains[2]": "range(5, 0, -2)",
                    "poles.real": "linspace(-1, -0.5, 3)",
                },
            },
        )
    )
    assert [a.values for a in plan.axes] == [(0.1, 0.2, 0.3), (5, 3, 1), (-1.0, -0.75, -0.5)]


def test_random_samples_are_seeded_bounded_and_keep_pairs(tmp_path):
    def plan_for(seed):
        return sweeps.load_spec(
            write_spec(
                tmp_path,
                {
                    "base": FIG09,
                    "random": {
                        "n": 50,
                        "seed": seed,
                        "axes": {
                            "poles.pairs[0].re": "uniform(-8, -2)",
                            "controller.gains[0]": "loguniform(500, 5000)",
                            "simulation.impact": ["none", "rigid"],
                        },
                    },
                },
            )
        )

    a, b, c = plan_for(3), plan_for(3), plan_for(4)
    assert a.n_rows == 50 and a.mode == "random"
    for key in a.axis_values:
        assert list(a.axis_values[key]) == list(b.axis_values[key])
    assert not np.array_equal(a.axis_values["poles.pairs[0].re"], c.axis_values["poles.pairs[0].re"])
    re_parts = a.axis_values["poles.pairs[0].re"].astype(float)
    gains = a.axis_values["controller.gains[0]"].astype(float)
    assert np.all((re_parts >= -8) & (re_parts < -2)) and np.all((gains >= 500) & (gains < 5000))
    assert set(a.axis_values["simulation.impact"]) == {"none", "rigid"}
    poles = a.experiment(17).controller.poles
    assert poles[1] == complex(re_parts[17], 5) and poles[2] == poles[1].conjugate()


def test_set_replaces_and_adds_axes(tmp_path):
    spec = write_spec(tmp_path, small_spec())
    plan = sweeps.load_spec(spec, ["poles.real=[-0.5, -0.3, -0.1]", "poles.pairs[0].im=linspace(4, 6, 3)"])
    assert [a.key for a in plan.axes] == ["poles.pairs[0].re", "poles.pairs[1].re", "poles.real", "poles.pairs[0].im"]
    assert plan.grid_shape == (2, 2, 3, 3)
    assert plan.axes[2].values == (-0.5, -0.3, -0.1)
    random_spec = write_spec(
        tmp_path, {"base": FIG09, "random": {"n": 5, "axes": {"poles.real": "uniform(-1, 0)"}}}, "random.yaml"
    )
    plan = sweeps.load_spec(random_spec, ["controller.gains[1]=uniform(800, 1200)"])
    assert [a.key for a in plan.axes] == ["poles.real", "controller.gains[1]"] and plan.axes[1].law == "uniform"


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"gird": {"poles.real": [-1]}}, "gird: unknown key"),
        ({"random": {"n": 3, "axes": {"poles.real": "uniform(-1, 0)"}}}, "grid or random, not both"),
        ({"grid": {"poles.pairs[2].re": [1]}}, "has 2 conjugate pair(s)"),
        ({"grid": {"poles.imag": [1]}}, "unknown pole axis 'poles.imag'"),
        ({"grid": {"poles.real": "linspace(1, 2)"}}, "linspace(a, b, n)"),
        ({"grid": {"poles.real": "uniform(-1, 0)"}}, "belongs in a random sweep"),
        ({"grid": {"simulation.control_period": [1.5e-4]}}, "whole multiple of dt"),
        ({"grid": {"controller.gains": [[1, 2, 3]]}}, "must be numbers or strings"),
        ({"designs": ["table3_pole_9"]}, "unknown design 'table3_pole_9'"),
        ({"base": "no_such_base.yaml"}, "no_such_base.yaml: no such file"),
    ],
)
def test_bad_specs_are_refused_with_one_line_and_exit_2(tmp_path, change, expected):
    spec = write_spec(tmp_path, small_spec(**change))
    result = invoke("sweep-poles", spec, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert expected in result.stderr and "Traceback" not in result.output
    assert str(spec) in result.stderr or "no_such_base" in expected
    assert not (tmp_path / "out").exists()


def test_bad_set_and_scheduler_exit_2(tmp_path):
    spec = write_spec(tmp_path, small_spec())
    result = invoke("sweep-poles", spec, "--set", "poles.real", "--out", tmp_path / "out")
    assert result.exit_code == 2 and "expected KEY=VALUES" in result.stderr
    result = invoke("sweep-poles", spec, "--scheduler", "somewhere:8786", "--out", tmp_path / "out")
    assert result.exit_code == 2 and "tcp://HOST:PORT or local-dask" in result.stderr


def test_missing_dask_gives_a_clear_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ConfigError, match=r"pip install 'mlflc\[dask\]'"):
        make_executor(1, "local-dask")


# ----------------------------------------------------------------------------- a finished sweep


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small")
    spec = write_spec(folder, small_spec())
    result = invoke("sweep-poles", spec, "--workers", 2, "--out", folder / "sweeps", "--json")
    assert result.exit_code == 0, result.output
    return spec, folder / "sweeps" / "small.h5", json.loads(result.stdout), result.stderr


def test_sweep_runs_every_design_and_reports(small_sweep):
    _spec, path, summary, stderr = small_sweep
    assert summary["complete"] and summary["counts"] == {"completed": 10} and summary["failed"] == 0
    assert summary["n_designs"] == 10 and summary["workers"] == 2 and Path(summary["file"]) == path
    assert not path.with_name("small.h5.partial").exists()
    # stderr is not a terminal here: plain progress lines, then the summary.
    assert "small: 10/10 designs (100%)" in stderr and "small: 10 designs (10 completed)" in stderr


def test_sweep_file_reads_with_xarray_indexed_by_design(small_sweep):
    xarray = pytest.importorskip("xarray")
    _, path, _, _ = small_sweep
    with xarray.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["kind"] == "mlflc-sweep"
        assert list(ds["design"].values) == list(range(10)) and ds["performance_index"].dims == ("design",)
        assert ds["rms_error_deg"].dims == ("design", "link") and ds["peak_torque"].dims == ("design", "motor")
        assert ds["poles_re"].dims == ("design", "pole") and ds["status"].dtype == np.int8
        assert list(ds["name"].values[:2]) == ["fig07_large_error", "fig09_small_error"]
        assert "pending" in ds["status"].attrs["legend"] and (ds["status"] == 0).all()
        row = ds.sel(design=9)
        assert (float(row["poles.pairs[0].re"]), float(row["poles.pairs[1].re"]), float(row["poles.real"])) == (
            -3.0,
            6.0,
            -0.1794,
        )
        assert list(row["poles_im"].values) == [0, 5, -5, 5, -5]
        # The stored metrics are those of the same design run on its own.
        metrics = mlflc.simulate(sweeps.experiment_from_row(path, 9), record=False).metrics
        for name, value in metrics.items():
            if name not in TIMING:
                np.testing.assert_array_equal(row[name].values, value, err_msg=name)


def test_top_lists_the_best_completed_designs(small_sweep):
    _, path, _, _ = small_sweep
    result = invoke("sweep-poles", "--top", 3, "--by", "performance_index", path, "--json")
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)
    index = columns(path, ["performance_index"])["performance_index"]
    assert [r["value"] for r in rows] == sorted(index)[:3]
    # Ties (a named design is also a grid point here) go by row, as a stable sort orders them.
    assert [r["row"] for r in rows] == list(np.argsort(index, kind="stable")[:3])
    table = invoke("sweep-poles", "--top", 2, "--by", "max_error_deg[0]", path).stdout.splitlines()
    assert table[0].split()[:3] == ["rank", "row", "name"] and "max_error_deg[0] (stance)" in table[0]
    assert len(table) == 4
    result = invoke("sweep-poles", "--top", 2, "--by", "speed", path)
    assert result.exit_code == 2 and "unknown metric 'speed'" in result.stderr


def test_by_without_top_is_refused_before_the_sweep_runs(tmp_path):
    spec = write_spec(tmp_path, small_spec())
    result = invoke("sweep-poles", spec, "--by", "performance_index", "--workers", 1, "--out", tmp_path / "sweeps")
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("sweep-poles: --by ranks the designs --top K lists; give --top K"), result.stderr
    assert f"or run {spec} without --by" in result.stderr and len(result.stderr.splitlines()) == 1
    assert not (tmp_path / "sweeps").exists()


def test_experiment_from_row_rebuilds_designs_and_rejects_bad_input(small_sweep, tmp_path):
    _, path, _, _ = small_sweep
    named = sweeps.experiment_from_row(path, 1)
    assert named.name == "fig09_small_error" and named.controller.poles == list(PAPER_DESIGNS["fig09_small_error"])
    swept = sweeps.experiment_from_row(path, 4)
    assert swept.name == "small-row4" and swept.controller.poles == [-1.0, -6 + 5j, -6 - 5j, 6 + 5j, 6 - 5j]
    assert swept.simulation.duration == 0.4
    with pytest.raises(ConfigError, match=r"row 10 does not exist \(the sweep has rows 0-9\)"):
        sweeps.experiment_from_row(path, 10)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(ConfigError, match="not an mlflc sweep file"):
        sweeps.experiment_from_row(other, 0)
    with pytest.raises(ConfigError, match="no such sweep file"):
        sweeps.experiment_from_row(tmp_path / "missing.h5", 0)


def test_run_from_sweep_reruns_a_row_with_its_series(small_sweep, tmp_path):
    _, path, _, _ = small_sweep
    result = invoke("run", "--from-sweep", path, "--row", 4, "--out", tmp_path / "runs", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["name"] == "small-row4" and summary["status"] == "completed"
    stored = columns(path, ["performance_index", "steps"])
    assert summary["metrics"]["performance_index"] == stored["performance_index"][4]
    with h5py.File(Path(summary["run_dir"]) / "result.h5") as f:
        assert f["time"].shape[0] == 401  # 0.4 s, every 10th of 4000 steps, plus t = 0
        np.testing.assert_allclose(f["design/poles_re"][()], [-1, -6, -6, 6, 6])
    # Overrides apply on top of the row; bad combinations exit 2 without writing.
    shorter = invoke(
        "run", "--from-sweep", path, "--row", 4, "simulation.duration=0.1", "--out", tmp_path / "r2", "--json"
    )
    assert shorter.exit_code == 0 and json.loads(shorter.stdout)["metrics"]["distance"] < summary["metrics"]["distance"]
    for args, message in [
        (["--from-sweep", path], "needs --row"),
        (["--from-sweep", path, "--row", 99], "row 99 does not exist"),
        (["--row", 1, FIG09], "--row goes with --from-sweep"),
        (["--from-sweep", path, "--row", 1, FIG09], "not both"),
    ]:
        bad = invoke("run", *args, "--out", tmp_path / "bad")
        assert bad.exit_code == 2 and message in bad.stderr, bad.stderr
    assert not (tmp_path / "bad").exists()


def test_existing_sweep_file_is_never_overwritten(small_sweep):
    spec, path, _, _ = small_sweep
    before = path.stat().st_mtime_ns
    result = invoke("sweep-poles", spec, "--out", path.parent)
    assert result.exit_code == 2 and "already exists" in result.stderr
    assert path.stat().st_mtime_ns == before


def test_plot_sweep_draws_a_heat_map(small_sweep, tmp_path):
    _, path, _, _ = small_sweep
    files = plots.plot_sweep(path, tmp_path / "plots", "rms_error_deg[2]", "png", 80)
    assert files == [tmp_path / "plots" / "rms_error_deg_2.png"]
    assert files[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="unknown metric"):
        plots.plot_sweep(path, tmp_path / "plots", "nonsense", "png", 80)


def design_work(plan) -> dict:
    """What the sweep's workers are sent: its base, with its designs' changes applied as a sweep applies them."""
    return VariantRunner(plan.base, apply=apply_assignment, source=plan.source).work


def test_rows_written_out_of_order_land_in_their_rows(tmp_path):
    # A resumed sweep's batches can hold rows with gaps between them, in any order.
    plan = sweeps.load_spec(write_spec(tmp_path, small_spec()))
    path = tmp_path / "rows.h5"
    store.create_file(path, plan, utc_now())
    tasks = [(r, plan.variant(r)) for r in (7, 2, 5)]
    result = run_batch(design_work(plan), tasks)
    with h5py.File(path, "r+") as f:
        store.SweepWriter(f).write(result)
    got = columns(path, ["status", "performance_index", "rms_error_deg"])
    assert list(np.flatnonzero(got["status"] == RunStatus.COMPLETED)) == [2, 5, 7]
    for k, (row, _) in enumerate(tasks):
        assert got["performance_index"][row] == result["columns"]["performance_index"][k]
        np.testing.assert_array_equal(got["rms_error_deg"][row], result["columns"]["rms_error_deg"][k])


# ----------------------------------------------------------------------------- failures


def failing_spec() -> dict:
    # dt 2e-4 with a 0.3 ms control period is invalid only together; a huge gait constant
    # diverges. (No input makes a validated run raise: see the test after this one.)
    return {
        "name": "failing",
        "base": FIG09,
        "overrides": {"simulation.duration": 0.3},
        "grid": {
            "simulation.dt": [1.0e-4, 2.0e-4],
            "simulation.control_period": [1.0e-3, 3.0e-4],
            "gait.omega": [3.094, 1.0e300],
        },
    }


def expected_status(dt, period, omega):
    if dt == 2e-4 and period == 3e-4:
        return RunStatus.INVALID
    return RunStatus.DIVERGED if omega == 1e300 else RunStatus.COMPLETED


def test_failing_designs_are_recorded_and_the_sweep_completes(tmp_path):
    spec = write_spec(tmp_path, failing_spec())
    result = invoke("sweep-poles", spec, "--workers", 2, "--out", tmp_path, "--json")
    assert result.exit_code == 4, result.output
    summary = json.loads(result.stdout)
    assert summary["complete"] and summary["counts"] == {"completed": 3, "diverged": 3, "invalid": 2}
    plan = sweeps.load_spec(spec)
    with h5py.File(tmp_path / "failing.h5", "r") as f:
        status, messages = f["status"][:], [m.decode() for m in f["message"][:]]
        index = f["performance_index"][:]
    for row in range(plan.n_rows):
        assert status[row] == expected_status(*[v for _, v in plan.assignment(row)]), row
        if status[row] == RunStatus.INVALID:
            assert "must be a whole multiple of dt" in messages[row]
        elif status[row] == RunStatus.DIVERGED:
            assert messages[row].startswith("diverged (non-finite state) at t = ")
        else:
            assert messages[row] == "" and np.isfinite(index[row])


def test_a_design_that_raises_is_recorded_as_an_error(tmp_path, monkeypatch):
    """The worker records an exception as the row's result; validation leaves no input that raises, so one is made."""
    from mlflc import simulation

    plan = sweeps.load_spec(write_spec(tmp_path, small_spec()))

    def explode(inputs, *args, **kwargs):
        raise ValueError("cannot allocate the step buffers")

    monkeypatch.setattr(simulation, "run_kernel", explode)
    out = run_batch(design_work(plan), [(3, plan.variant(3))])
    assert out["status"].tolist() == [RunStatus.ERROR] and out["rows"].tolist() == [3]
    assert out["message"] == ["ValueError: cannot allocate the step buffers"]
    assert np.isnan(out["columns"]["performance_index"][0])


def test_fail_fast_stops_at_the_first_failure_and_keeps_the_partial_file(tmp_path):
    spec = write_spec(tmp_path, failing_spec())
    result = invoke("sweep-poles", spec, "--workers", 1, "--fail-fast", "--out", tmp_path, "--json")
    assert result.exit_code == 4, result.output
    summary = json.loads(result.stdout)
    assert not summary["complete"] and summary["stopped"].startswith("row ") and "--fail-fast stopped" in result.stderr
    assert summary["counts"]["pending"] > 0 and not (tmp_path / "failing.h5").exists()
    assert Path(summary["file"]) == tmp_path / "failing.h5.partial"


class AllAtOnce:
    """An in-process executor whose batches all finish together: one wait returns every one in flight."""

    workers, slots, label, generation = 1, 4, "in process, all at once", 0

    def prepare(self, work):
        return work

    def submit(self, fn, work, tasks):
        from concurrent.futures import Future

        future = Future()
        future.set_result(fn(work, tasks))
        return future

    def wait(self, futures, timeout):
        return list(futures)

    def lost(self, exc):
        return None

    def close(self, cancel):
        pass


def test_fail_fast_writes_every_batch_that_arrived_with_the_failing_one(tmp_path):
    # Rows 0-3 are in flight together (batches of one); row 1 diverges. The others arrived in the
    # same wait: they are in the file, not left pending to be run again on --resume.
    plan = sweeps.load_spec(write_spec(tmp_path, failing_spec()))
    summary = sweeps.run_sweep(plan, tmp_path, batch_size=1, fail_fast=True, executor=AllAtOnce())
    assert not summary.complete and summary.stopped.startswith("row 1: diverged")
    status = store.check_resumable(summary.path, plan)
    expected = [expected_status(*(value for _, value in plan.assignment(row))) for row in range(4)]
    assert list(status[:4]) == expected and np.all(status[4:] == RunStatus.PENDING)
    assert summary.ran == 4


# ----------------------------------------------------------------------------- reliability

KILL_HALFWAY = textwrap.dedent("""
    import os, signal, sys
    from mlflc import sweep as sweeps

    class KillHalfway:
        def start(self, total, done, failed, label):
            self.total, self.done = total, done

        def advance(self, done, failed):
            self.done += done
            if self.done >= self.total // 2:
                os.kill(os.getpid(), signal.SIGKILL)

        def close(self):
            pass

    sweeps.run_sweep(sweeps.load_spec(sys.argv[1]), sys.argv[2], workers=2, batch_size=2, progress=KillHalfway())
""")


def resume_spec(**changes) -> dict:
    spec = {
        "name": "resumable",
        "base": FIG09,
        "overrides": {"simulation.duration": 0.4},
        "grid": {"poles.pairs[0].re": "linspace(-8, -3, 6)", "poles.real": [-1.0, -0.5, -0.1794]},
        "designs": ["fig09_small_error"],
    }
    spec.update(changes)
    return spec


def end_session(session_id: int) -> None:
    """SIGKILL whatever of a session this test started is left (the killed client's workers)."""
    psutil = pytest.importorskip("psutil")
    for process in psutil.process_iter():
        try:
            if os.getsid(process.pid) == session_id:
                process.kill()
        except (ProcessLookupError, PermissionError, psutil.Error):
            continue


def test_sweep_killed_halfway_resumes_to_the_same_results(tmp_path):
    spec = write_spec(tmp_path, resume_spec())
    reference = sweeps.run_sweep(sweeps.load_spec(spec), tmp_path / "reference", workers=2, batch_size=2)
    assert reference.complete and reference.counts == {"completed": 19}

    killed = subprocess.Popen(
        [sys.executable, "-c", KILL_HALFWAY, str(spec), str(tmp_path / "killed")], start_new_session=True
    )
    try:
        assert killed.wait(timeout=120) == -signal.SIGKILL
    finally:
        end_session(killed.pid)
    partial = tmp_path / "killed" / "resumable.h5.partial"
    assert partial.exists() and not (tmp_path / "killed" / "resumable.h5").exists()
    with h5py.File(partial, "r") as f:
        done_before = np.flatnonzero(f["status"][:] != RunStatus.PENDING)
        wall_before = f["wall_time"][:][done_before]
    assert 19 // 2 <= done_before.size < 19

    # Without --resume, or with a changed spec or base, the partial file is left alone.
    with pytest.raises(ConfigError, match="continue it with --resume"):
        sweeps.run_sweep(sweeps.load_spec(spec), tmp_path / "killed", workers=2)
    with pytest.raises(ConfigError, match="the sweep spec changed"):
        sweeps.run_sweep(sweeps.load_spec(spec, ["poles.real=[-1.0]"]), tmp_path / "killed", resume=True)
    changed_base = write_spec(tmp_path, resume_spec(overrides={"simulation.duration": 0.5}), "changed.yaml")
    with pytest.raises(ConfigError, match="the base experiment changed"):
        sweeps.run_sweep(sweeps.load_spec(changed_base), tmp_path / "killed", resume=True)

    resumed = sweeps.run_sweep(sweeps.load_spec(spec), tmp_path / "killed", workers=2, resume=True)
    assert resumed.complete and resumed.ran == 19 - done_before.size
    final = tmp_path / "killed" / "resumable.h5"
    expected, got = columns(tmp_path / "reference" / "resumable.h5"), columns(final)
    for name in RESULT_COLUMNS:
        np.testing.assert_array_equal(got[name], expected[name], err_msg=name)
    # The rows finished before the kill were not run again.
    np.testing.assert_array_equal(columns(final, ["wall_time"])["wall_time"][done_before], wall_before)


def test_ctrl_c_stops_cleanly_and_resume_finishes_without_redoing(tmp_path):
    # 2 s walks, so that the sweep is still running when Ctrl-C comes.
    spec = write_spec(
        tmp_path,
        resume_spec(
            name="interrupted",
            overrides={"simulation.duration": 2.0},
            grid={"poles.pairs[0].re": "linspace(-8, -3, 80)", "poles.real": [-1.0, -0.5, -0.1794]},
        ),
    )
    command = [
        str(Path(sys.executable).with_name("mlflc")),
        "sweep-poles",
        str(spec),
        "--workers",
        "2",
        "--out",
        str(tmp_path),
    ]
    client = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert "241 designs (0 done before)" in client.stderr.readline()
        time.sleep(0.5)
        os.killpg(client.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole process group
        stderr = client.stderr.read()
        assert client.wait(timeout=60) == 130, stderr
    finally:
        end_session(client.pid)
    assert "continue with mlflc sweep-poles" in stderr and "--resume" in stderr and "Traceback" not in stderr
    with h5py.File(tmp_path / "interrupted.h5.partial", "r") as f:
        done = int(np.count_nonzero(f["status"][:] != RunStatus.PENDING))
    assert 0 < done < 241
    result = invoke("sweep-poles", spec, "--workers", 2, "--out", tmp_path, "--resume", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["complete"] and summary["counts"] == {"completed": 241} and summary["ran"] == 241 - done


def test_a_lost_local_worker_is_replaced_and_its_batch_retried(tmp_path):
    psutil = pytest.importorskip("psutil")

    class KillOneWorker:
        def start(self, total, done, failed, label):
            self.killed = None

        def advance(self, done, failed):
            if self.killed is None:
                self.killed = workers[0].pid
                workers[0].kill()

        def close(self):
            pass

    spec = write_spec(tmp_path, resume_spec(name="lost"))
    progress = KillOneWorker()
    before = {p.pid for p in psutil.Process().children()}
    executor = make_executor(2)
    workers = [
        p
        for p in psutil.Process().children()
        if p.pid not in before and "resource_tracker" not in " ".join(p.cmdline())
    ]
    assert len(workers) == 2
    try:
        summary = sweeps.run_sweep(sweeps.load_spec(spec), tmp_path, batch_size=2, progress=progress, executor=executor)
    finally:
        executor.close(cancel=True)
    assert progress.killed is not None and executor.generation == 1  # one restart of the pool
    assert summary.complete and summary.counts == {"completed": 19} and summary.ran == 19


# ----------------------------------------------------------------------------- Dask


def test_dask_cluster_on_loopback_gives_the_same_results(small_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec, local_file, _, _ = small_sweep
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        result = invoke("sweep-poles", spec, "--out", tmp_path, "--json", env={"DASK_SCHEDULER_ADDRESS": address})
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["executor"] == f"Dask cluster at {address}" and summary["counts"] == {"completed": 10}
    expected, got = columns(local_file), columns(tmp_path / "small.h5")
    for name in RESULT_COLUMNS:
        np.testing.assert_array_equal(got[name], expected[name], err_msg=name)


def test_local_dask_scheduler_starts_its_own_cluster(small_sweep, tmp_path):
    pytest.importorskip("distributed")
    spec, local_file, _, _ = small_sweep
    result = invoke("sweep-poles", spec, "--scheduler", "local-dask", "--workers", 1, "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["executor"] == "local Dask cluster of 1 worker" and summary["counts"] == {"completed": 10}
    expected, got = columns(local_file), columns(tmp_path / "small.h5")
    for name in RESULT_COLUMNS:
        np.testing.assert_array_equal(got[name], expected[name], err_msg=name)


def test_the_paper_design_axis_sets_each_rows_poles_before_pole_axes_move_them(tmp_path):
    spec = small_spec(
        grid={"paper_design": ["table2_pole_1.0", "fig07_large_error"], "poles.real": [-0.5]},
        designs=[],
    )
    result = invoke("sweep-poles", write_spec(tmp_path, spec), "--workers", 1, "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    got = columns(tmp_path / "small.h5", ["poles_re", "poles_im"])
    with h5py.File(tmp_path / "small.h5", "r") as f:
        names = [v.decode() if isinstance(v, bytes) else v for v in f["paper_design"][:]]
    assert names == ["table2_pole_1.0", "fig07_large_error"]
    # The printed designs with their real pole moved to -0.5 (Table 2: -5±5i, 4.8±5i; Fig. 7: -3±5i, 3±5i).
    printed = {"table2_pole_1.0": [-0.5, -5, -5, 4.8, 4.8], "fig07_large_error": [-0.5, -3, -3, 3, 3]}
    for row, name in enumerate(names):
        assert sorted(got["poles_re"][row]) == pytest.approx(sorted(printed[name]))
        assert sorted(np.abs(got["poles_im"][row])) == pytest.approx([0, 5, 5, 5, 5])


@pytest.mark.parametrize(
    "grid, message",
    [
        ({"paper_design": ["fig99"]}, "names of the paper's designs"),
        ({"paper_design": ["fig07_large_error"], "controller.poles[0]": [-1.0]}, "cannot be swept together"),
    ],
)
def test_bad_paper_design_axes_exit_2(tmp_path, grid, message):
    result = invoke("sweep-poles", write_spec(tmp_path, small_spec(grid=grid, designs=[])), "--out", tmp_path)
    assert result.exit_code == 2 and message in result.output, result.output


def test_a_sweep_changes_its_base_as_written(tmp_path):
    # The base leaves the poles to their default (Fig. 9's design) and the inertias to the rods
    # of E2: pole axes move the default's poles, and a mass axis moves the torso's inertia with it.
    base = write_spec(tmp_path, {"name": "b", "simulation": {"duration": 0.3}}, name="base.yaml")
    spec = {"name": "written", "base": str(base), "grid": {"poles.real": [-0.5], "robot.m2": [30.0, 60.0]}}
    plan = sweeps.load_spec(write_spec(tmp_path, spec))
    result = run_batch(design_work(plan), [(r, plan.variant(r)) for r in range(plan.n_rows)])
    assert list(result["status"]) == [RunStatus.COMPLETED] * 2
    from mlflc import simulate
    from mlflc.config import load_config

    for row, mass in enumerate([30.0, 60.0]):
        written = load_config(base, [f"robot.m2={mass}", 'controller.poles=[-0.5, "-6+5j", "-6-5j", "6+5j", "6-5j"]'])
        alone = simulate(written, record=False).metrics
        assert result["columns"]["performance_index"][row] == alone["performance_index"]
