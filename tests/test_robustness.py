"""Nothing a user made is lost, whatever the disk does.

The commands run as the installed console script (``.venv/bin/mlflc``) where a test is about
the process itself: its exit code, its stderr, what it leaves on disk, its worker processes.
Full and read-only disks are small tmpfs mounts (skipped where mounting is not allowed). No
test asserts a wall-clock time (``benchmarks/stop_latency.py`` measures how fast a signal
acts); the waits are only there so that a process that never ends fails the test.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import FIG09, invoke
from mlflc import simulation
from mlflc.cli.app import ExitCode

MLFLC = str(Path(sys.executable).with_name("mlflc"))
#: Long enough for any of these commands to end after a signal; a process still running then never ends.
PATIENCE = 60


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
