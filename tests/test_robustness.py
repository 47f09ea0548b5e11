"""Nothing a user made is lost, whatever the disk, the signals or a second process do.

The commands run as the installed console script (``.venv/bin/mlflc``) where a test is about
the process itself: its exit code, its stderr, what it leaves on disk, its worker processes.
Full and read-only disks are small tmpfs mounts (skipped where mounting is not allowed). No
test asserts a wall-clock time (``benchmarks/stop_latency.py`` measures how fast a signal
acts); the waits are only there so that a process that never ends fails the test.
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from conftest import FIG09, ROOT, invoke
from mlflc import simulation, sinks, stability
from mlflc import sweep as sweeps
from mlflc.cli.app import EXIT_CODES_HELP, ExitCode
from mlflc.config import ConfigError, load_config
from mlflc.status import RunStatus
from mlflc.storage import atomic_write, utc_now
from mlflc.sweep import store

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

MLFLC = str(Path(sys.executable).with_name("mlflc"))
#: Long enough for any of these commands to end after a signal; a process still running then never ends.
PATIENCE = 60


def write_spec(folder: Path, name="small", duration=0.4, poles_real=(-1.0, -0.1794), **changes) -> Path:
    spec = {
        "name": name,
        "base": str(FIG09),
        "overrides": {"simulation.duration": duration},
        "grid": {"poles.pairs[0].re": [-6, -3], "poles.pairs[1].re": [3, 6], "poles.real": list(poles_real)},
        "designs": ["fig07_large_error", "fig09_small_error"],
        **changes,
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def mlflc(*args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([MLFLC, *map(str, args)], text=True, **kwargs)


def finish(process: subprocess.Popen) -> tuple[int, str]:
    """Exit code and stderr of a process started with ``stderr=PIPE`` (killed if it never ends)."""
    try:
        _, err = process.communicate(timeout=PATIENCE)
    except subprocess.TimeoutExpired:
        process.kill()
        for stream in (process.stdout, process.stderr):  # a process it started may still hold them
            if stream is not None:
                stream.close()
        raise AssertionError(f"{process.args} (or a process it started) still ran after {PATIENCE} s") from None
    return process.returncode, err


def all_done(path: Path) -> bool:
    with h5py.File(path, "r") as f:
        return bool(np.all(f["status"][:] != RunStatus.PENDING))


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its reaper does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False


@pytest.fixture
def small_disk(tmp_path):
    """``mount(size_kib, read_only=False) -> Path``: a tmpfs of that size, unmounted after the test."""
    mounted = []

    def mount(size_kib: int, read_only: bool = False) -> Path:
        where = tmp_path / f"disk{len(mounted)}"
        where.mkdir()
        options = f"size={size_kib}k" + (",ro" if read_only else "")
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True, text=True
        )
        if done.returncode:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip() or 'mount failed'}")
        mounted.append(where)
        return where

    yield mount
    for where in mounted:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(disk: Path, leave: int) -> Path:
    """Fill ``disk`` with one file so that about ``leave`` bytes stay free."""
    filler = disk / "filler"
    free = shutil.disk_usage(disk).free
    with open(filler, "wb") as f:
        f.write(b"\0" * max(0, free - leave))
    return filler


# ----------------------------------------------------------------------------- 1. an unusable --out, a full disk


def unusable_out(kind: str, tmp_path: Path, small_disk) -> Path:
    if kind == "a file":
        (tmp_path / "taken").write_text("mine\n")
        return tmp_path / "taken"
    if kind == "under a file":
        (tmp_path / "taken").write_text("mine\n")
        return tmp_path / "taken" / "runs"
    if kind == "read-only":
        return small_disk(64, read_only=True) / "runs"
    if os.geteuid() == 0:
        pytest.skip("root may write into a folder without write permission")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    return locked / "runs"


KINDS = ["a file", "under a file", "read-only", "no permission"]
#: stability, reproduce and export refused an --out that is a file before this check was added.
UNUSABLE = [(command, kind) for command in ("run", "sweep-poles", "plot") for kind in KINDS] + [
    (command, kind) for command in ("stability", "reproduce", "export") for kind in KINDS if kind != "a file"
]


@pytest.mark.parametrize("command, kind", UNUSABLE)
def test_an_unusable_out_is_refused_before_any_work(tmp_path, small_disk, monkeypatch, request, kind, command):
    import mlflc.batch
    import mlflc.plots
    import mlflc.reproduce
    import mlflc.stability
    from mlflc.sweep import runner

    out = unusable_out(kind, tmp_path, small_disk)
    run = request.getfixturevalue("short_run") if command == "plot" else None

    def no_work(*args, **kwargs):
        raise AssertionError("work started before --out was checked")

    for module, name in (
        (simulation, "run_experiment"),
        (runner, "make_executor"),
        (mlflc.batch, "make_executor"),
        (mlflc.stability, "analyze"),
        (mlflc.reproduce, "reproduce"),
        (mlflc.plots, "render"),
    ):
        monkeypatch.setattr(module, name, no_work)
    if command == "plot":
        result = invoke("plot", run, "--out", out)
    elif command == "run":
        result = invoke("run", FIG09, "simulation.duration=600", "--out", out)
    elif command == "sweep-poles":
        result = invoke("sweep-poles", write_spec(tmp_path, duration=600), "--out", out)
    elif command == "stability":
        result = invoke("stability", FIG09, "--out", out)
    elif command == "export":
        result = invoke("export", FIG09, "--out", out)
    else:
        result = invoke("reproduce", "--only", "fig09-design", "--out", out)
    assert result.exit_code == ExitCode.INVALID, result.output
    assert f"--out {out}" in result.stderr and "Traceback" not in result.output
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.mark.parametrize(
    "size_kib, duration, compress",
    [(1024, 60, 0), (3072, 30, 9)],
    ids=["refused-before-the-write", "full-inside-hdf5"],
)
def test_a_run_on_a_full_disk_says_so_in_one_line_and_keeps_nothing(small_disk, size_kib, duration, compress):
    disk = small_disk(size_kib)
    done = subprocess.run(
        [MLFLC, "run", FIG09, f"simulation.duration={duration}", "--compress", str(compress), "--out", disk / "runs"],
        capture_output=True,
        text=True,
        timeout=PATIENCE,
    )
    assert done.returncode == ExitCode.ERROR, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "nothing was kept" in lines[0], lines
    assert list((disk / "runs").iterdir()) == []


def test_a_run_started_with_stderr_closed_keeps_its_result(tmp_path):
    # `mlflc run ... 2>&-`: descriptor 2 is free for the first file the run opens.
    done = subprocess.run(
        [MLFLC, "run", FIG09, "simulation.duration=0.05", "--out", tmp_path],
        stdout=subprocess.PIPE,
        text=True,
        timeout=PATIENCE,
        preexec_fn=lambda: os.close(2),
    )
    assert done.returncode == ExitCode.OK
    run_dir = Path(done.stdout.strip())
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml", "meta.json", "result.h5"]
    with h5py.File(run_dir / "result.h5") as f:
        assert f.attrs["status"] == "completed" and f["time"].size > 1
    assert json.loads((run_dir / "meta.json").read_text())["status"] == "completed"


def test_export_on_a_nearly_full_disk_says_so_in_one_line_and_writes_nothing(small_disk):
    disk = small_disk(256)
    fill(disk, 8 * 1024)  # room for the check of --out, not for the three files
    out = disk / "fsc"
    result = invoke("export", FIG09, "--out", out)
    assert result.exit_code == ExitCode.ERROR, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "nothing was written" in lines[0], lines
    assert list(out.iterdir()) == []


def test_stability_on_a_nearly_full_disk_says_so_in_one_line_and_keeps_nothing(small_disk):
    disk = small_disk(256)
    fill(disk, 8 * 1024)  # room for the check of --out, not for the stability file
    out = disk / "stability"
    arguments = ["-q", "stability", FIG09, "--members", "24", "--decay-steps", "2", "--workers", "1", "--out", out]
    done = subprocess.run([MLFLC, *map(str, arguments)], capture_output=True, text=True, timeout=PATIENCE)
    assert done.returncode == ExitCode.ERROR, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "nothing was kept" in lines[0], lines
    assert list(out.iterdir()) == []


# ----------------------------------------------------------------------------- 2. signals


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    result = invoke("run", FIG09, "simulation.duration=2", "--out", out, "--json")
    assert result.exit_code == 0, result.output
    return Path(json.loads(result.stdout)["run_dir"])


def wait_for(condition, what: str):
    until = time.monotonic() + PATIENCE
    while not condition():
        if time.monotonic() > until:
            raise AssertionError(f"never saw {what}")
        time.sleep(0.02)


def partial_size(out: Path) -> int:
    files = list(out.glob("*/result.h5.partial"))
    return files[0].stat().st_size if files else -1


PHASES = {
    # A 2000 s walk storing a sample a second: the kernel's segments are nearly all of the work.
    "simulation": ["run", FIG09, "simulation.duration=2000", "simulation.record_every=10000"],
    # Every step stored and deflated at level 9: writing is nearly all of the work (20 times the kernel's).
    "writing": ["run", FIG09, "simulation.duration=20", "simulation.record_every=1", "--compress", "9"],
}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", ["simulation", "writing", "plotting"])
def test_a_stop_signal_ends_the_command_in_every_phase_and_leaves_nothing_finished(tmp_path, short_run, phase, signum):
    out = tmp_path / "out"
    if phase == "plotting":
        plots = short_run / "plots"
        shutil.rmtree(plots, ignore_errors=True)
        process = mlflc("plot", short_run, "--kind", "all", stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
        wait_for(plots.exists, "the plots folder")
    else:
        process = mlflc(*PHASES[phase], "--out", out, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
        if phase == "simulation":
            wait_for(lambda: partial_size(out) >= 0, "result.h5.partial")
            time.sleep(1.5)  # past loading the compiled kernel
        else:
            wait_for(lambda: partial_size(out) > 1 << 20, "result.h5.partial grow")  # the first chunks are written
    process.send_signal(signum)
    code, err = finish(process)
    expected = ExitCode.INTERRUPTED if signum == signal.SIGINT else ExitCode.TERMINATED
    assert code == expected, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert err.strip().splitlines()[-1] == ("interrupted" if signum == signal.SIGINT else "terminated")
    if phase == "plotting":
        left = sorted(p.name for p in (short_run / "plots").iterdir())
        assert "index.html" not in left and not [name for name in left if name.endswith(".partial")], left
        assert not [p for p in os.listdir(short_run) if p.endswith(".partial")]
    else:
        assert list(out.iterdir()) == []  # the run directory went with what it held


@pytest.mark.parametrize("stopping", [True, False], ids=["on a stop", "otherwise"])
def test_a_pools_complaint_about_workers_ended_on_a_stop_is_not_shown(monkeypatch, capsys, stopping):
    # Python 3.11's process pool raises InvalidStateError in its management thread when the workers a
    # stop ended had futures already cancelled (seen in the plotting phase of the test above).
    import threading
    from concurrent.futures import InvalidStateError

    from mlflc import cli

    monkeypatch.setattr(cli, "_received", [signal.SIGINT] if stopping else [])
    monkeypatch.setattr(threading, "excepthook", cli._thread_exception)

    def complain():
        raise InvalidStateError("CANCELLED: <Future state=cancelled>")

    thread = threading.Thread(target=complain)
    thread.start()
    thread.join()
    assert ("InvalidStateError" in capsys.readouterr().err) is not stopping


#: The most integration steps one kernel call may take: about 20 ms at the kernel's 5 million steps a
#: second (docs/guide/speed.md), so a stop signal, which acts between calls, ends a walk within 0.5 s
#: even on a machine ten times slower.
MAX_CALL_STEPS = 100_000


@pytest.mark.parametrize("stored", [True, False], ids=["series stored", "metrics only"])
def test_a_walk_at_the_smallest_dt_runs_in_short_kernel_calls(stored):
    # dt = 1e-6 s with a sample every 10^6 steps: a simulated second is a million steps.
    dt = 1e-6
    experiment = load_config(
        FIG09, [f"simulation.dt={dt}", "simulation.duration=0.5", "simulation.record_every=1000000"]
    )
    reached: list[float] = []  # the simulated time after each kernel call, s
    sink = sinks.MemorySink(series=True) if stored else None
    raw, _ = simulation.run_experiment(experiment, sink, reached.append)
    assert raw["status"] == "completed" and raw["n_integrated"] == round(0.5 / dt)
    steps_per_call = np.diff([0.0, *reached]) / dt
    assert steps_per_call.max() <= MAX_CALL_STEPS * (1 + 1e-9), steps_per_call


def children_of(pid: int) -> list[int]:
    psutil = pytest.importorskip("psutil")
    try:
        return [child.pid for child in psutil.Process(pid).children()]
    except psutil.NoSuchProcess:
        return []


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_sweep_workers_end_with_their_client_and_a_pipe_after_it_ends(tmp_path, signum):
    spec = write_spec(tmp_path, name="long", duration=20, grid={"poles.real": np.linspace(-1, -0.1, 40).tolist()})
    client = mlflc(
        "sweep-poles", spec, "--workers", 2, "--out", tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    reader = subprocess.Popen(["cat"], stdin=client.stdout, stdout=subprocess.DEVNULL)
    client.stdout.close()
    workers = []
    try:
        assert "designs (0 done before)" in client.stderr.readline()
        wait_for(lambda: len(children_of(client.pid)) >= 2, "two workers")
        workers = children_of(client.pid)
        client.send_signal(signum)
        code, err = finish(client)
        reader.wait(timeout=PATIENCE)  # `mlflc sweep-poles ... | cat` ends: no worker holds the pipe
        wait_for(lambda: not any(alive(pid) for pid in workers), "the workers end")
    finally:
        for pid in [*workers, reader.pid]:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
    if signum == signal.SIGTERM:
        assert code == ExitCode.TERMINATED and "--resume" in err and "Traceback" not in err, err
    else:
        assert code == -signal.SIGKILL
    partial = tmp_path / "long.h5.partial"
    status = store.check_resumable(partial, sweeps.load_spec(spec))
    assert np.any(status == RunStatus.PENDING)
    again = invoke("sweep-poles", spec, "--workers", 2, "--out", tmp_path, "--resume", "--json")
    assert again.exit_code == 0 and json.loads(again.stdout)["ran"] == int(np.sum(status == RunStatus.PENDING))


def test_plot_workers_end_with_their_killed_client_and_leave_no_partial_figure(tmp_path, short_run):
    client = mlflc("plot", short_run, "--kind", "all", "--out", tmp_path / "plots", stdout=subprocess.DEVNULL)
    workers = []
    try:
        wait_for(lambda: len(children_of(client.pid)) >= 2, "two plot workers")
        workers = children_of(client.pid)
        client.kill()
        client.wait(timeout=PATIENCE)
        wait_for(lambda: not any(alive(pid) for pid in workers), "the plot workers end")
    finally:
        for pid in [*workers, client.pid]:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert not list((tmp_path / "plots").glob("*.partial"))


def test_a_sweep_whose_stderr_reader_goes_away_ends_with_its_workers(tmp_path):
    # `mlflc sweep-poles SPEC 2>&1 | head -1`: the progress line after the first finds no reader.
    spec = write_spec(tmp_path)
    client = mlflc(
        "sweep-poles", spec, "--workers", 2, "--out", tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    workers = []
    try:
        assert "designs (0 done before)" in client.stderr.readline()
        workers = children_of(client.pid)
        client.stderr.close()
        code = client.wait(timeout=PATIENCE)
        wait_for(lambda: not any(alive(pid) for pid in workers), "the workers end")
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the sweep still ran {PATIENCE} s after its stderr's reader went away") from None
    finally:
        for pid in [*workers, client.pid]:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert code == ExitCode.ERROR
    assert np.all(store.check_resumable(tmp_path / "small.h5.partial", sweeps.load_spec(spec)) != RunStatus.PENDING)


# ----------------------------------------------------------------------------- 3. exclusive outputs


def test_two_writers_of_one_file_never_share_a_temporary_name(tmp_path):
    target = tmp_path / "figure.png"
    with atomic_write(target) as first, atomic_write(target) as second:
        assert first != second
        first.write_bytes(b"first")
        second.write_bytes(b"second")
    assert target.read_bytes() == b"first" and list(tmp_path.iterdir()) == [target]  # the last to complete


def test_a_file_written_without_replace_never_replaces_one_made_meanwhile(tmp_path):
    target = tmp_path / "report.json"
    with pytest.raises(FileExistsError), atomic_write(target, replace=False) as tmp:
        tmp.write_text("mine")
        target.write_text("somebody's")  # another process, meanwhile
    assert target.read_text() == "somebody's" and list(tmp_path.iterdir()) == [target]


def test_two_stability_analyses_started_together_each_keep_their_file(tmp_path):
    # The same experiment and options in the same second: the same first choice of name.
    arguments = ["-q", "stability", FIG09, "--members", 24, "--decay-steps", 2, "--workers", 1, "--out", tmp_path]
    pair = [mlflc(*arguments, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outputs = [p.communicate(timeout=PATIENCE) for p in pair]
    assert [p.returncode for p in pair] == [0, 0], outputs
    files = sorted(Path(out.strip()) for out, _ in outputs)
    assert files[0] != files[1] and sorted(tmp_path.iterdir()) == files
    for path in files:
        assert stability.read_stability(path)


def test_two_reproduces_into_one_out_one_writes_and_the_other_is_refused(tmp_path):
    arguments = ["-q", "reproduce", "--only", "fig09-design", "--members", 2, "--workers", 1, "--out", tmp_path]
    pair = [mlflc(*arguments, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    results = [finish(p) for p in pair]
    assert sorted(code for code, _ in results) == [0, 2], results
    refused = next(err for code, err in results if code == 2)
    assert "another reproduce is writing it" in refused or "give --replace" in refused, refused
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html", "report.json", "report.md"]
    assert json.loads((tmp_path / "report.json").read_text())["claims"]


def test_two_exports_into_one_out_one_writes_and_the_other_says_the_files_exist(tmp_path):
    for trial in range(2):
        out = tmp_path / f"out{trial}"
        pair = [
            mlflc("export", FIG09, "--out", out, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)
        ]
        results = [finish(p) for p in pair]
        assert sorted(code for code, _ in results) == [0, 2], results
        refused = next(err for code, err in results if code == 2)
        # One line of error; before it, where the first export took over WAIT_NOTICE_AFTER to
        # write (a loaded machine), the notice that the second waited for it.
        lines = refused.strip().splitlines()
        errors = [line for line in lines if not (line.startswith("warning: ") and "waiting for it to end" in line)]
        assert len(errors) == 1 and "exists (use --force to replace it)" in errors[0], refused
        assert sorted(p.name for p in out.iterdir()) == ["cascade.json", "fsc.fis", "fsc.fll"]
        assert json.loads((out / "cascade.json").read_text())


def test_an_export_waits_for_another_export_into_its_folder(tmp_path):
    from mlflc.storage import OutputLock

    out = tmp_path / "fsc"
    out.mkdir()
    with OutputLock(out / "cascade.json", "export"):
        process = mlflc("export", FIG09, "--out", out, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert "another export is writing it" in process.stderr.readline()
        assert process.poll() is None and [p.name for p in out.iterdir()] == ["cascade.json.lock"]
    code, err = finish(process)
    assert code == ExitCode.OK, err
    assert sorted(p.name for p in out.iterdir()) == ["cascade.json", "fsc.fis", "fsc.fll"]


def test_a_plot_waits_for_another_plot_into_its_folder(tmp_path, short_run):
    from mlflc.plots import PLOT_LOCK
    from mlflc.storage import OutputLock

    out = tmp_path / "plots"
    out.mkdir()
    with OutputLock(out, "plot", lock=out / PLOT_LOCK):
        process = mlflc(
            "plot", short_run, "--kind", "trajectories", "--out", out, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        assert "another plot is writing it" in process.stderr.readline()
        assert process.poll() is None and [p.name for p in out.iterdir()] == [PLOT_LOCK]
    code, err = finish(process)
    assert code == ExitCode.OK, err
    assert [p.name for p in out.iterdir()] == ["trajectories.png"]


def test_two_plots_of_one_run_into_one_out_both_write_whole_figures(tmp_path, short_run):
    from PIL import Image

    out = tmp_path / "plots"
    arguments = ["-q", "plot", short_run, "--kind", "trajectories", "--kind", "steps", "--out", out]
    pair = [mlflc(*arguments, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    results = [finish(p) for p in pair]
    assert [code for code, _ in results] == [0, 0], results
    assert sorted(p.name for p in out.iterdir()) == ["steps.png", "trajectories.png"]
    for figure in out.iterdir():
        with Image.open(figure) as image:
            image.verify()


def test_two_runs_into_one_out_each_keep_their_directory_and_the_report_is_whole(tmp_path):
    from xml.etree import ElementTree

    junit = tmp_path / "ci.xml"
    arguments = ["-q", "run", FIG09, "simulation.duration=0.05", "--out", tmp_path / "runs", "--junit", junit]
    pair = [mlflc(*arguments, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outputs = [p.communicate(timeout=PATIENCE) for p in pair]
    assert [p.returncode for p in pair] == [0, 0], outputs
    run_dirs = sorted(Path(out.strip()) for out, _ in outputs)
    assert (
        run_dirs[0] != run_dirs[1]
        and sorted(p for p in (tmp_path / "runs").iterdir() if not p.is_symlink()) == run_dirs
    )
    for run_dir in run_dirs:
        assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml", "meta.json", "result.h5"]
    assert ElementTree.parse(junit).getroot().find(".//testcase") is not None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ci.xml", "runs"]


# ----------------------------------------------------------------------------- sweeps: exclusive, in place, checked


def test_identical_sweeps_started_together_one_runs_and_the_other_is_refused(tmp_path):
    spec = write_spec(tmp_path)
    for trial in range(2):
        out = tmp_path / f"out{trial}"
        pair = [mlflc("sweep-poles", spec, "--workers", 1, "--out", out, stderr=subprocess.PIPE) for _ in range(2)]
        results = [finish(p) for p in pair]
        codes = sorted(code for code, _ in results)
        assert codes == [0, 2], results
        refused = next(err for code, err in results if code == 2)
        assert "another sweep is writing it" in refused or "already exists" in refused, refused
        assert "Traceback" not in refused
        assert sorted(p.name for p in out.iterdir()) == ["small.h5"]  # no partial file, no lock left
        assert all_done(out / "small.h5")


def test_a_sweep_held_by_another_process_is_refused_with_its_owner(tmp_path):
    from mlflc.storage import OutputLock

    spec = write_spec(tmp_path)
    plan = sweeps.load_spec(spec)
    final, partial = sweeps.output_paths(plan, tmp_path / "out")
    final.parent.mkdir()
    with OutputLock(final, "sweep"):
        result = invoke("sweep-poles", spec, "--out", final.parent)
    assert result.exit_code == 2, result.output
    assert f"pid {os.getpid()}" in result.stderr and "another sweep is writing it" in result.stderr
    assert not partial.exists() and not final.exists()


def test_a_stale_lock_is_taken_over_and_reported(tmp_path):
    spec = write_spec(tmp_path)
    plan = sweeps.load_spec(spec)
    final, _ = sweeps.output_paths(plan, tmp_path / "out")
    final.parent.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    owner = {"pid": int(dead.stdout), "host": os.uname().nodename, "started_utc": "2020-01-01T00:00:00+00:00"}
    # A sweep that was killed (nobody holds the lock); then one killed after it had finished the file.
    for resume in ([], ["--resume"]):
        Path(f"{final}.lock").write_text(json.dumps(owner))
        result = invoke("sweep-poles", spec, "--workers", 1, "--out", final.parent, *resume)
        assert result.exit_code == 0, result.output
        assert all_done(final)
        note = next(line for line in result.stderr.splitlines() if "took over the lock" in line)
        assert "no longer running" in note and f"pid {owner['pid']}" in note and "since 2020-01-01" in note, note
        assert not Path(f"{final}.lock").exists()


def test_a_sweep_whose_disk_fills_keeps_a_partial_file_that_resumes(tmp_path, small_disk):
    spec = write_spec(tmp_path)
    plan = sweeps.load_spec(spec)
    store.create_file(tmp_path / "sample.h5", plan, utc_now())
    size = (tmp_path / "sample.h5").stat().st_size
    disk = small_disk(4 * size // 1024 + 256)
    # Room for the partial file and a little, not for the finished file written beside it.
    filler = fill(disk, size + 16 * 1024)
    out = disk / "sweeps"
    done = subprocess.run([MLFLC, "sweep-poles", spec, "--workers", "2", "--out", out], capture_output=True, text=True)
    assert done.returncode == ExitCode.ERROR, done.stderr
    message = done.stderr.strip().splitlines()[-1]
    assert "No space left on device" in message and "the finished designs are kept in" in message, message
    assert "--resume" in message and "Traceback" not in done.stderr
    partial = out / "small.h5.partial"
    assert sorted(p.name for p in out.iterdir()) == ["small.h5.partial"]
    assert np.all(store.check_resumable(partial, plan) != RunStatus.PENDING)  # every design was kept

    filler.unlink()
    resumed = invoke("sweep-poles", spec, "--workers", 2, "--out", out, "--resume", "--json")
    assert resumed.exit_code == 0, resumed.output
    assert json.loads(resumed.stdout)["ran"] == 0  # nothing was computed twice
    reference = sweeps.run_sweep(plan, tmp_path / "reference", workers=1)
    with h5py.File(out / "small.h5") as got, h5py.File(reference.path) as expected:
        for name in ("status", "performance_index", "rms_error_deg", "rk4_steps", "t_end", "poles_re"):
            np.testing.assert_array_equal(got[name][:], expected[name][:], err_msg=name)
        assert [s["designs_run"] for s in json.loads(got.attrs["sessions"])] == [10, 0]


@pytest.mark.parametrize(
    "free, code", [(0, ExitCode.INVALID), (12 * 1024, ExitCode.ERROR)], ids=["full", "nearly-full"]
)
def test_a_sweep_on_a_disk_too_full_to_start_leaves_nothing_in_the_way(tmp_path, small_disk, free, code):
    spec = write_spec(tmp_path)
    disk = small_disk(512)
    filler = fill(disk, free)
    out = disk / "sweeps"
    result = invoke("sweep-poles", spec, "--workers", 1, "--out", out)
    assert result.exit_code == code, result.output
    assert "No space left on device" in result.stderr and "Traceback" not in result.output
    assert list(out.iterdir()) == []  # no partial file that would block the next sweep, no lock
    filler.unlink()
    again = invoke("sweep-poles", spec, "--workers", 1, "--out", out)
    assert again.exit_code == 0, again.output


def test_rows_are_written_in_place_so_a_session_never_grows_the_file(tmp_path):
    spec = write_spec(tmp_path, grid={"simulation.dt": [1e-4, 2e-4], "simulation.control_period": [1e-3, 3e-4]})
    plan = sweeps.load_spec(spec)
    partial = tmp_path / "out" / "small.h5.partial"
    sizes = []

    class Watch:
        def start(self, total, done, failed, label):
            sizes.append(partial.stat().st_size)

        def advance(self, done, failed):
            sizes.append(partial.stat().st_size)

        def close(self):
            sizes.append(partial.stat().st_size)

    summary = sweeps.run_sweep(plan, tmp_path / "out", workers=1, batch_size=1, progress=Watch())
    assert summary.counts["invalid"] == 1 and summary.counts["completed"] == 5  # messages were written too
    assert len(sizes) == plan.n_rows + 2 and len(set(sizes)) == 1, sizes


def damage(partial: Path, how: str, n_rows: int) -> str:
    """Damage a partial sweep file whose rows from 2 on are pending; the problem the refusal must name."""
    if how == "truncated":
        data = partial.read_bytes()
        partial.write_bytes(data[: len(data) // 2])
        return "cannot be"
    with h5py.File(partial, "r+") as f:
        if how == "done without results":
            f["status"][3] = RunStatus.COMPLETED
            return "1 row(s) marked done have no t_end (first: row 3)"
        if how == "unknown status":
            f["status"][5] = 7
            return "row 5 has status 7"
        if how == "short column":
            del f["performance_index"]
            f["performance_index"] = np.zeros(n_rows - 1)
            return f"/performance_index is float64({n_rows - 1},), expected float64({n_rows},)"
        if how == "missing column":
            del f["t_end"]
            return "dataset /t_end is missing"
        if how == "other axis values":
            f["poles.real"][4] = -0.5
            return "/poles.real does not hold the axis values of the spec"
        if how == "failed without a message":
            f["status"][2] = RunStatus.ERROR
            return "1 failed row(s) have no message (first: row 2)"
        if how == "older format":
            f.attrs["format_version"] = 1
            return "in format 1, this mlflc writes format 2"
    raise ValueError(how)


DAMAGES = [
    "truncated",
    "done without results",
    "unknown status",
    "short column",
    "missing column",
    "other axis values",
    "failed without a message",
    "older format",
]


@pytest.mark.parametrize("how", DAMAGES)
def test_resume_refuses_a_damaged_partial_file_and_says_how_to_start_over(tmp_path, how):
    # Rows 0 and 1 are invalid (a control period of 1.5 integration steps): --fail-fast stops the
    # sweep at the first of them to report (two batches of one design are in flight), rows 2 on pending.
    grid = {"simulation.dt": [2e-4, 1e-4], "simulation.control_period": [3e-4, 1e-3], "poles.real": [-1.0, -0.1794]}
    spec = write_spec(tmp_path, grid=grid, designs=[])
    plan = sweeps.load_spec(spec)
    _, partial = sweeps.output_paths(plan, tmp_path / "out")
    stopped = sweeps.run_sweep(plan, partial.parent, workers=1, batch_size=1, fail_fast=True)
    assert stopped.stopped and not stopped.complete
    intact = store.check_resumable(partial, plan)  # the file as the sweep left it passes the check
    assert RunStatus.INVALID in intact[:2] and np.all(intact[2:] == RunStatus.PENDING)
    problem = damage(partial, how, plan.n_rows)
    before = partial.read_bytes()
    result = invoke("sweep-poles", spec, "--workers", 1, "--out", partial.parent, "--resume")
    assert result.exit_code == ExitCode.INVALID, result.output
    assert str(partial) in result.stderr and problem in result.stderr, result.stderr
    assert f"delete {partial}" in result.stderr and "to start over" in result.stderr
    assert partial.read_bytes() == before and sorted(p.name for p in partial.parent.iterdir()) == [partial.name]
    with pytest.raises(ConfigError, match=re.escape(problem)):
        store.check_resumable(partial, plan)


# ----------------------------------------------------------------------------- the documented codes


def test_every_exit_code_is_documented_in_help_and_the_guide():
    results_page = (ROOT / "docs" / "guide" / "results.md").read_text(encoding="utf-8")
    table = results_page[results_page.index("## Exit codes") :]
    documented = {int(code) for code in re.findall(r"^\| (\d+) \|", table, flags=re.MULTILINE)}
    assert documented == {int(code) for code in ExitCode}
    for code in ExitCode:
        assert re.search(rf"\b{int(code)} ", EXIT_CODES_HELP), code


@pytest.mark.parametrize("held, notice_after, warned", [(0.3, 2.0, False), (0.6, 0.1, True)])
def test_a_writer_that_waits_says_so_only_when_the_wait_is_long(tmp_path, monkeypatch, held, notice_after, warned):
    import threading
    import warnings

    from mlflc import storage

    monkeypatch.setattr(storage, "WAIT_NOTICE_AFTER", notice_after)
    final = tmp_path / "out"
    taken, released = threading.Event(), []

    def hold():
        with storage.OutputLock(final, "export"):
            taken.set()
            time.sleep(held)
            released.append(time.monotonic())

    holder = threading.Thread(target=hold)
    holder.start()
    taken.wait()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with storage.OutputLock(final, "export", wait=True):
            got = time.monotonic()
    holder.join()
    assert got >= released[0]  # it waited for the other writer to end
    said = [str(w.message) for w in caught if "waiting for it to end" in str(w.message)]
    assert len(said) == (1 if warned else 0), said
