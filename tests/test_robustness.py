"""Nothing a user made is lost, whatever the disk or the signals do.

The commands run as the installed console script (``.venv/bin/mlflc``) where a test is about
the process itself: its exit code, its stderr, what it leaves on disk, its worker processes.
Full and read-only disks are small tmpfs mounts (skipped where mounting is not allowed). No
test asserts a wall-clock time (``benchmarks/stop_latency.py`` measures how fast a signal
acts); the waits are only there so that a process that never ends fails the test.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import FIG09, invoke
from mlflc import simulation
from mlflc import sweep as sweeps
from mlflc.cli.app import ExitCode
from mlflc.config import load_config
from mlflc.status import RunStatus
from mlflc.sweep import store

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
UNUSABLE = [("run", kind) for kind in KINDS] + [
    (command, kind) for command in ("stability", "reproduce", "export") for kind in KINDS if kind != "a file"
]


@pytest.mark.parametrize("command, kind", UNUSABLE)
def test_an_unusable_out_is_refused_before_any_work(tmp_path, small_disk, monkeypatch, kind, command):
    import mlflc.reproduce
    import mlflc.stability
    import mlflc.sweep

    out = unusable_out(kind, tmp_path, small_disk)

    def no_work(*args, **kwargs):
        raise AssertionError("work started before --out was checked")

    for module, name in (
        (simulation, "run_experiment"),
        (mlflc.sweep, "make_executor"),
        (mlflc.stability, "analyze"),
        (mlflc.reproduce, "reproduce"),
    ):
        monkeypatch.setattr(module, name, no_work)
    if command == "run":
        result = invoke("run", FIG09, "simulation.duration=600", "--out", out)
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


def test_export_on_a_nearly_full_disk_says_so_in_one_line_and_writes_nothing(small_disk):
    disk = small_disk(256)
    fill(disk, 8 * 1024)  # room for the check of --out, not for the three files
    out = disk / "fsc"
    result = invoke("export", FIG09, "--out", out)
    assert result.exit_code == ExitCode.ERROR, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "nothing was written" in lines[0], lines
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


#: The most integration steps one kernel call may take: about 20 ms at the kernel's 5 million steps a
#: second (README, "Speed"), so a stop signal, which acts between calls, ends a walk within 0.5 s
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
    sink = simulation.MemorySink(series=True) if stored else None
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
