"""``mlflc tune``: the search finds a known optimum, resumes after SIGKILL to its total, shares a
study between processes, certifies on starts the search never saw, and refuses bad specs."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIGS, FIG09, invoke
from mlflc.tune import TuneError, load_spec


def write_spec(folder: Path, **changes) -> Path:
    """A small spec on Fig. 9 (short walks), with top-level sections replaced by ``changes``."""
    spec = {
        "name": "small",
        "scenarios": [{"experiment": str(FIG09), "name": "fig09", "overrides": {"simulation.duration": 0.6}}],
        "space": {
            "poles.real": {"low": -3.0, "high": -0.05},
            "controller.gains[0]": {"low": 300.0, "high": 3000.0, "scale": "log"},
        },
        "objectives": [{"metric": "absolute_index", "direction": "minimize"}],
        "constraints": [{"metric": "walk_fraction", "min": 0.75}],
        "protocol": {"members": 3, "seed": 0},
        "certify": {"best": 2, "members": 64, "seed": 1, "stability": False},
    }
    spec.update(changes)
    path = folder / "spec.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def finished_trials(out: Path) -> list[tuple]:
    """(number, state, params as JSON) of every trial of the study in ``out``."""
    with sqlite3.connect(out / "study.db") as db:
        trials = db.execute("SELECT trial_id, number, state FROM trials ORDER BY number").fetchall()
        params = db.execute("SELECT trial_id, param_name, param_value FROM trial_params").fetchall()
    by_trial: dict = {}
    for trial_id, name, value in params:
        by_trial.setdefault(trial_id, {})[name] = value
    return [(number, state, json.dumps(by_trial.get(tid, {}), sort_keys=True)) for tid, number, state in trials]


#: The installed console script.
MLFLC = Path(sys.executable).with_name("mlflc")


def mlflc(*args, **popen):
    return subprocess.Popen([MLFLC, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, **popen)


# ----------------------------------------------------------------------------- the search itself


def test_the_search_finds_a_known_optimum(tmp_path):
    """TPE on a quadratic bowl with its minimum at (1.5, -2) inside [-5, 5]², and a constraint that
    cuts off the bowl's other half: within 80 trials the best feasible point lies within 0.5 of it."""
    import optuna

    from mlflc.tune.search import Search, Told, open_storage, optimize
    from mlflc.tune.spec import Parameter

    storage = open_storage(f"sqlite:///{tmp_path / 'synthetic.db'}")
    study = optuna.create_study(storage=storage, study_name="bowl", directions=["minimize"])
    space = [Parameter("x", -5.0, 5.0), Parameter("y", -5.0, 5.0)]
    search = Search(study, space, 80, "tpe", seed=3, checks=["x >= 0"])

    def bowl(params):
        x, y = params["x"], params["y"]
        return Told(values=[(x - 1.5) ** 2 + (y + 2.0) ** 2], violations=[-x], attrs={"feasible": x >= 0})

    optimize(search, bowl)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 80
    best = min((t for t in done if t.params["x"] >= 0), key=lambda t: t.values[0])
    assert abs(best.params["x"] - 1.5) < 0.5 and abs(best.params["y"] + 2.0) < 0.5
    # The constraint reached the sampler: most trials after the random start keep x >= 0.
    later = [t.params["x"] >= 0 for t in done[20:]]
    assert sum(later) > 0.7 * len(later)


def test_a_pruned_trial_stops_at_the_member_that_makes_the_walk_fraction_impossible():
    from mlflc.status import RunStatus
    from mlflc.tune.evaluate import TrialWalks
    from mlflc.tune.spec import spec_from_data

    spec = spec_from_data(
        {
            "scenarios": [{"experiment": str(FIG09)}],
            "space": {"controller.gains[0]": {"low": 100.0, "high": 200.0}},
            "objectives": [{"metric": "absolute_index"}],
            "constraints": [{"metric": "walk_fraction", "min": 0.75}],
            "protocol": {"members": 8},
        },
        "spec",
        None,
        "spec",
    )
    walks = TrialWalks(spec, {})
    name = spec.scenarios[0].name

    def batch(statuses):
        n = len(statuses)
        from mlflc.batch.variants import result_columns

        return {"status": np.array(statuses, dtype=np.int8), "columns": result_columns(n), "message": [""] * n}

    walks.record(name, [0, 1], batch([RunStatus.FELL, RunStatus.COMPLETED]))
    assert walks.stopped is None  # 2 of 8 may fall
    walks.record(name, [2, 3], batch([RunStatus.FELL, RunStatus.COMPLETED]))
    assert walks.stopped is None
    walks.record(name, [4], batch([RunStatus.DIVERGED]))
    assert walks.stopped is not None and "3 of 8" in walks.stopped
    assert not walks.feasible and walks.violations()[0] > 0


# ----------------------------------------------------------------------------- resume, sharing


@pytest.mark.end_to_end
def test_a_search_killed_with_sigkill_resumes_to_exactly_its_total_as_if_never_killed(tmp_path):
    spec = write_spec(tmp_path, protocol={"members": 4, "seed": 0})
    total = 14
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    args = ("tune", spec, "--trials", total, "--workers", 1, "--json")
    process = mlflc(*args, "--out", killed, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        try:
            with sqlite3.connect(killed / "study.db") as db:
                done = db.execute("SELECT COUNT(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0]
        except sqlite3.OperationalError:  # not created yet
            done = 0
        if done >= 4:
            break
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    before = [t for t in finished_trials(killed) if t[1] == "COMPLETE"]
    assert 4 <= len(before) < total, "the kill came too late to test a resume"

    resumed = subprocess.run([MLFLC, *map(str, args), "--out", killed], capture_output=True)
    assert resumed.returncode == 0, resumed.stderr.decode()
    never = subprocess.run([MLFLC, *map(str, args), "--out", whole], capture_output=True)
    assert never.returncode == 0, never.stderr.decode()

    trials = finished_trials(killed)
    complete = [t for t in trials if t[1] == "COMPLETE"]
    failed = [t for t in trials if t[1] == "FAIL"]
    assert len(complete) == total
    assert len(failed) <= 1  # the trial in flight when the process was killed
    # What finished before the kill was kept and not evaluated again: those trials are still there,
    # and the resumed process ran only the rest.
    assert set(before) <= set(complete)
    assert json.loads(resumed.stdout)["trials_run_here"] == total - len(before)
    # A killed trial was sampled again: its parameters are among the finished ones.
    # A killed trial that had its parameters was sampled again (one killed while it was asked for
    # was never walked, and is not).
    walked = [f for f in failed if len(json.loads(f[2])) == 2]
    assert all(any(f[2] == c[2] for c in complete) for f in walked), (failed, complete)
    # One trial at a time: the same evaluations, in the same order, as a search never killed.
    assert [c[2] for c in complete] == [c[2] for c in finished_trials(whole) if c[1] == "COMPLETE"]
    assert json.loads(resumed.stdout)["winner"]["params"] == json.loads(never.stdout)["winner"]["params"]


@pytest.mark.end_to_end
def test_each_scenario_of_a_trial_walks_its_own_experiment_on_a_pool(tmp_path):
    """Two scenarios in flight on one pool of workers: each trial's figures are those of its own scenario."""
    import optuna

    from mlflc.batch import make_executor
    from mlflc.batch.variants import Variant, run_variants
    from mlflc.sweep.axes import apply_assignment
    from mlflc.tune.evaluate import search_members
    from mlflc.tune.runner import run_trials
    from mlflc.tune.search import Search, open_storage, outcome

    spec = load_spec(
        write_spec(
            tmp_path,
            scenarios=[
                {"experiment": str(FIG09), "name": "short", "overrides": {"simulation.duration": 0.3}},
                {"experiment": str(FIG09), "name": "long", "overrides": {"simulation.duration": 0.9}},
            ],
            objectives=[{"metric": "distance", "stat": "median", "scenario": "long", "direction": "maximize"}],
            constraints=[],
        )
    )
    study = optuna.create_study(storage=open_storage(f"sqlite:///{tmp_path / 's.db'}"), directions=["maximize"])
    executor = make_executor(2)
    try:
        run_trials(spec, Search(study, spec.space, 3, "tpe", 0, spec.checks), executor)
    finally:
        executor.close(cancel=True)
    for trial in study.trials:
        for scenario in spec.scenarios:
            members = search_members(scenario, spec.members, spec.seed)
            out = run_variants(
                scenario.experiment,
                [Variant(changes=(*trial.params.items(), *m.changes)) for m in members],
                apply=apply_assignment,
            )
            assert outcome(trial)["walked"][scenario.name] == int(np.sum(out["status"] == 0))
        direct = np.median(out["columns"]["distance"])  # the long scenario, the objective's
        assert trial.values[0] == pytest.approx(direct, rel=1e-12)


def share_one_study(spec: Path, folder: Path, total: int, storage: str | None = None) -> list[int]:
    """Two ``mlflc tune`` processes on one study, the second started once the first has finished a
    trial (so that both have trials left to run): how many trials each ran."""
    storage_args = ("--storage", storage) if storage else ()

    def start(k: int):
        out = folder / ("shared" if storage is None else f"out{k}")
        return mlflc("tune", spec, "--trials", total, "--workers", 1, "--out", out, *storage_args, "--json")

    first = start(0)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and first.poll() is None:
        if "COMPLETE" in [t[1] for t in trials_of(first_study(folder, storage))]:
            break
        time.sleep(0.05)
    second = start(1)
    results = [p.communicate(timeout=600) for p in (first, second)]
    assert first.returncode == 0 and second.returncode == 0, [r[1].decode()[-2000:] for r in results]
    return [json.loads(r[0])["trials_run_here"] for r in results]


def first_study(folder: Path, storage: str | None):
    return storage or folder / "shared" / "study.db"


def trials_of(study) -> list[tuple]:
    """(number, state) of the study's trials, from its SQLite file or database URL; [] before it exists."""
    import optuna

    try:
        if isinstance(study, Path):
            with sqlite3.connect(study) as db:
                return db.execute("SELECT number, state FROM trials").fetchall()
        return [(t.number, t.state.name) for t in optuna.load_study(study_name="small", storage=study).trials]
    except Exception:  # not created yet
        return []


#: Trials of the shared studies: enough that the first process is still asking when the second starts.
SHARED_TRIALS = 60
#: Their walks: longer than the others', so that a trial is mostly walking.
SHARED_SPEC = {
    "scenarios": [{"experiment": str(FIG09), "name": "fig09", "overrides": {"simulation.duration": 2.0}}],
    "protocol": {"members": 6, "seed": 0},
}


@pytest.mark.end_to_end
def test_two_processes_share_one_study_without_a_lost_or_duplicated_trial(tmp_path):
    spec = write_spec(tmp_path, **SHARED_SPEC)
    ran = share_one_study(spec, tmp_path, SHARED_TRIALS)
    complete = [t for t in finished_trials(tmp_path / "shared") if t[1] == "COMPLETE"]
    assert len(complete) == SHARED_TRIALS
    assert sum(ran) == SHARED_TRIALS and min(ran) > 0  # both worked on it, neither ran a trial twice


@pytest.mark.end_to_end
def test_a_changed_spec_is_refused_with_what_differs(tmp_path):
    spec = write_spec(tmp_path)
    out = tmp_path / "out"
    assert invoke("tune", spec, "--trials", 2, "--workers", 1, "--out", out).exit_code == 0
    write_spec(tmp_path, constraints=[{"metric": "walk_fraction", "min": 0.5}])
    result = invoke("tune", spec, "--trials", 3, "--workers", 1, "--out", out)
    assert result.exit_code == 2
    assert "constraints[0].low: stored 0.75, now 0.5" in result.output
    assert "Traceback" not in result.output


# ----------------------------------------------------------------------------- certification


def test_held_out_starts_share_none_with_the_search(tmp_path):
    from mlflc.config import experiment_from_data
    from mlflc.ensemble import member_offsets
    from mlflc.tune.certify import design_data
    from mlflc.tune.evaluate import search_members

    spec = load_spec(write_spec(tmp_path, protocol={"members": 16, "seed": 0}))
    scenario = spec.scenarios[0]
    searched = {
        tuple(
            np.round(
                [
                    *dict(v.changes)["simulation.initial_offset_deg"],
                    *dict(v.changes)["simulation.initial_rate_offset_deg_s"],
                ],
                12,
            )
        )
        for v in search_members(scenario, spec.members, spec.seed)
    }
    held = experiment_from_data(design_data(spec, scenario.name, {}), "held", "held")
    angles, rates = member_offsets(held)
    held_out = {tuple(np.round([*a, *r], 12)) for a, r in zip(angles, rates)}
    assert len(searched) == 16 and len(held_out) == 64
    assert not searched & held_out
    assert held.ensemble.seed == spec.certify_seed != spec.seed


@pytest.mark.end_to_end
def test_best_yaml_reproduces_the_reports_held_out_walk_fraction(tmp_path):
    """On human-size motors (some starts fall): ``mlflc run best.yaml`` walks the members the report says."""
    spec = write_spec(
        tmp_path,
        scenarios=[{"experiment": str(CONFIGS / "realistic_motors.yaml"), "name": "motors",
                    "overrides": {"simulation.duration": 1.5}}],
        constraints=[],
        objectives=[{"metric": "steps", "direction": "maximize"}],
    )  # fmt: skip
    out = tmp_path / "out"
    result = invoke("tune", spec, "--trials", 4, "--workers", 1, "--out", out, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    held = summary["winner"]["held_out"]
    run = invoke("run", out / "best.yaml", "--members", held["members"], "--json", "--out", tmp_path / "runs")
    ensemble = json.loads(run.stdout)["ensemble"]
    assert ensemble["members"] == 64
    assert ensemble["walked"] == held["walked"]["motors"]
    report = (out / "report.md").read_text()
    assert f"{held['walked']['motors']}/64" in report
    for name in ("tune.h5", "report.html", "history.png", "winner_torques.png"):
        assert (out / name).is_file()


def test_tune_h5_is_netcdf_readable(tmp_path):
    """The trials' file, made from a study of two synthetic trials, reads back with xarray."""
    import optuna
    import xarray as xr

    from mlflc.storage import utc_now
    from mlflc.tune.search import Search, Told, open_storage, optimize
    from mlflc.tune.store import dataset, write_dataset

    spec = load_spec(write_spec(tmp_path))
    study = optuna.create_study(storage=open_storage(f"sqlite:///{tmp_path / 's.db'}"), directions=["minimize"])
    search = Search(study, spec.space, 2, "tpe", 0, spec.checks)
    walked = {"fig09": 3}
    optimize(search, lambda p: Told([p["poles.real"] ** 2], [-0.1], {"feasible": True, "walked": walked}))
    path = write_dataset(dataset(study, spec, [], utc_now(), "sqlite"), tmp_path)
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert ds.attrs["kind"] == "mlflc-tune"
    assert list(ds["parameter"].values) == ["poles.real", "controller.gains[0]"]
    np.testing.assert_allclose(ds["values"].values[:, 0], ds["params"].values[:, 0] ** 2)
    assert ds["walked"].values.tolist() == [[3.0], [3.0]]


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"space": {"controller.nonsense": {"low": 1.0, "high": 2.0}}}, "controller.nonsense"),
        ({"space": {"controller.gains[0]": {"low": 5.0, "high": 5.0}}}, "the range is empty"),
        ({"space": {"controller.gains[0]": {"low": 6.0, "high": 5.0}}}, "low is above high"),
        ({"space": {"controller.gains[0]": {"low": 0.0, "high": 5.0, "scale": "log"}}}, "a log scale needs low > 0"),
        ({"objectives": [{"metric": "happiness"}]}, "unknown metric 'happiness'"),
        ({"objectives": [{"metric": "steps", "direction": "up"}]}, "direction"),
        ({"constraints": [{"metric": "walk_fraction", "min": 0.9, "scenario": "moon"}]}, "no scenario 'moon'"),
        ({"certify": {"seed": 0}}, "certify.seed"),
    ],
)
def test_a_bad_spec_names_its_line_and_field(tmp_path, change, expected):
    path = write_spec(tmp_path, **change)
    with pytest.raises(TuneError) as info:
        load_spec(path)
    message = str(info.value)
    assert expected in message
    assert message.startswith(f"{path}: line ")


@pytest.mark.end_to_end
def test_bad_input_exits_2_before_anything_runs(tmp_path):
    bad = write_spec(tmp_path, objectives=[{"metric": "happiness"}])
    out = tmp_path / "out"
    result = invoke("tune", bad, "--out", out)
    assert result.exit_code == 2 and "happiness" in result.output and "Traceback" not in result.output
    assert not out.exists()
    good = write_spec(tmp_path)
    unreachable = invoke("tune", good, "--out", out, "--storage", "postgresql://nobody@127.0.0.1:9/none")
    assert unreachable.exit_code == 2 and "--storage" in unreachable.output
    dask = invoke("tune", good, "--out", tmp_path / "d", "--dask", "not-an-address")
    assert dask.exit_code == 2 and "scheduler" in dask.output.lower()


@pytest.mark.parametrize("name", ["human_torque", "paper_gait"])
def test_the_shipped_specs_load(name):
    spec = load_spec(CONFIGS / "tune" / f"{name}.yaml")
    assert spec.constraints and spec.certify_members >= 64 and spec.certify_seed != spec.seed


@pytest.mark.end_to_end
def test_sigterm_ends_the_search_with_143_and_leaves_it_resumable(tmp_path):
    spec = write_spec(tmp_path, protocol={"members": 4, "seed": 0})
    out, total = tmp_path / "out", 40
    process = mlflc("tune", spec, "--trials", total, "--workers", 1, "--out", out)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        try:
            with sqlite3.connect(out / "study.db") as db:
                if db.execute("SELECT COUNT(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0] >= 3:
                    break
        except sqlite3.OperationalError:
            pass
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=30) == 143
    assert "Traceback" not in process.stderr.read().decode()
    assert len([t for t in finished_trials(out) if t[1] == "COMPLETE"]) < total
    resumed = subprocess.run(
        [MLFLC, *map(str, ("tune", spec, "--trials", total, "--workers", 1, "--out", out))], capture_output=True
    )
    assert resumed.returncode == 0, resumed.stderr.decode()[-2000:]
    assert len([t for t in finished_trials(out) if t[1] == "COMPLETE"]) == total


def _postgres_tools() -> tuple[str | None, str | None]:
    """``initdb`` and ``pg_ctl`` from PATH or Debian's ``postgresql`` package, or why not."""
    import glob
    import shutil

    for folder in [None, *sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)]:
        initdb, pg_ctl = (shutil.which(tool, path=folder) for tool in ("initdb", "pg_ctl"))
        if initdb and pg_ctl:
            return initdb, pg_ctl
    return None, None


@pytest.fixture
def postgres_url():
    """A PostgreSQL server of its own, on a Unix socket, for the test's duration (as the postgres user under root)."""
    import shutil
    import tempfile

    pytest.importorskip("psycopg2", reason="no psycopg2: the PostgreSQL driver is a test extra")
    initdb, pg_ctl = _postgres_tools()
    if initdb is None:
        pytest.skip("no PostgreSQL server here (Debian's postgresql package, which .ci/run installs)")
    as_user: list[str] = []
    folder = Path(tempfile.mkdtemp(prefix="mlflc-pg-"))
    if os.geteuid() == 0:  # the server refuses to run as root
        if shutil.which("runuser") is None:
            pytest.skip("running as root without runuser: cannot start PostgreSQL as another user")
        as_user = ["runuser", "-u", "postgres", "--"]
        shutil.chown(folder, "postgres")
    data, port = folder / "data", 54000 + os.getpid() % 1000
    options = f"-p {port} -k {folder} -c listen_addresses=''"
    for command in (
        [*as_user, initdb, "-D", data, "-A", "trust", "-U", "postgres"],
        [*as_user, pg_ctl, "-D", data, "-o", options, "-w", "-l", folder / "log", "start"],
    ):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:  # the machine's, not mlflc's: said, and skipped
            shutil.rmtree(folder, ignore_errors=True)
            pytest.skip(f"could not start PostgreSQL: {(done.stderr or done.stdout).strip()[-300:]}")
    try:
        yield f"postgresql+psycopg2://postgres@/postgres?host={folder}&port={port}"
    finally:
        subprocess.run([*as_user, pg_ctl, "-D", data, "-m", "immediate", "stop"], capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.end_to_end
def test_two_processes_share_one_study_on_a_postgresql_server(tmp_path, postgres_url):
    spec = write_spec(tmp_path, **SHARED_SPEC)
    ran = share_one_study(spec, tmp_path, SHARED_TRIALS, postgres_url)
    complete = [t for t in trials_of(postgres_url) if t[1] == "COMPLETE"]
    assert len(complete) == SHARED_TRIALS
    assert sum(ran) == SHARED_TRIALS and min(ran) > 0
