"""The kernel built ahead of time (mlflc.aot): it is the kernel, runs start without numba's compiler,
and wherever it cannot serve, numba's dispatcher does."""

import hashlib
import importlib.util
import inspect
import io
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import CONFIGS, FIG09, VARYING
from mlflc import aot, kernel, progress, simulation
from mlflc._jit import FASTMATH_FLAGS
from mlflc.config import load_config

#: The C compiler that builds Python's extensions here (pycc's, through setuptools), and their header.
COMPILER = (sysconfig.get_config_var("CC") or "cc").split()[0]
PYTHON_H = Path(sysconfig.get_paths()["include"]) / "Python.h"

pytestmark = [
    pytest.mark.end_to_end,
    pytest.mark.skipif(not aot.ENABLED, reason="MLFLC_AOT=0 or MLFLC_FASTMATH=0: runs use the dispatcher"),
    pytest.mark.skipif(shutil.which(COMPILER) is None, reason=f"no {COMPILER}: runs use the dispatcher"),
    pytest.mark.skipif(not PYTHON_H.exists(), reason=f"no {PYTHON_H}: runs use the dispatcher"),
]

#: Simulated time over which the extension and the dispatcher must agree, s. They are two builds
#: and may round differently (the guide's "Reproducibility"); a rounding grows e-fold in about 5 ms.
AGREEMENT_SECONDS = 0.02
AGREEMENT_TOLERANCE = 1e-9


#: Each of the kernel's parameters by name: its position among the arguments.
POSITION = {name: i for i, name in enumerate(inspect.signature(kernel.run_segment.py_func).parameters)}


def kernel_arguments(config, *overrides: str) -> tuple:
    """The arguments of a run's first kernel call, made as :func:`mlflc.simulation.run_kernel` makes
    them, to run the whole walk with every sample stored."""
    inputs = simulation.kernel_inputs(load_config(config, list(overrides)))
    options = inputs.options
    first_call = simulation.kernel_arguments(inputs, options, options.n_total // options.record_every + 2, 64)
    return (*first_call[:-1], options.n_total)


def copied(arguments: tuple) -> tuple:
    """``arguments`` with fresh copies of what the kernel writes."""
    *given, state, acc, delay_line, rng, record, steps, k_stop = arguments
    return (
        *given,
        state.copy(),
        acc.copy(),
        delay_line.copy(),
        rng.copy(),
        tuple(b.copy() for b in record),
        tuple(b.copy() for b in steps),
        k_stop,
    )


# A walk, a speed change, motors with lag, delay and limits and sensors with noise.
@pytest.mark.parametrize("config", [FIG09, VARYING, CONFIGS / "realistic_motors.yaml"])
def test_the_extension_runs_the_kernel(config):
    arguments = kernel_arguments(config, f"simulation.duration={AGREEMENT_SECONDS}", "simulation.record_every=1")
    runner = aot.segment_runner(arguments)
    assert runner is not kernel.run_segment
    built, jitted = copied(arguments), copied(arguments)
    assert runner(*built) == kernel.run_segment(*jitted)
    state, record = built[POSITION["state"]], built[POSITION["record"]]
    assert state[kernel.ST_STEPS_TAKEN] == arguments[POSITION["options"]].n_total
    np.testing.assert_allclose(state, jitted[POSITION["state"]], rtol=0, atol=AGREEMENT_TOLERANCE)
    for ours, theirs in zip(record, jitted[POSITION["record"]]):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=AGREEMENT_TOLERANCE)


def test_a_run_does_not_start_numbas_compiler():
    # numba imports its implementation of strings when it loads its registries, before any compiled
    # call (even of cached code); nothing else on a run's way imports it.
    script = (
        "import sys; from mlflc import simulate, load_config; "
        f"simulate(load_config({str(FIG09)!r}, ['simulation.duration=0.01'])); "
        "print('numba.cpython.unicode' in sys.modules)"
    )

    aot.segment_runner(kernel_arguments(FIG09, "simulation.duration=0.01"))  # built, if it was not yet

    def compiler_started(**env) -> bool:
        out = subprocess.run([sys.executable, "-c", script], env={**os.environ, **env}, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip() == "True"

    assert not compiler_started()
    assert compiler_started(MLFLC_AOT="0")


def test_the_extension_releases_the_gil_around_the_kernel():
    # Only a wrapper compiled with numba's release_gil flag calls PyEval_SaveThread; pycc's
    # default wrapper holds the GIL (numba's own helpers take it with PyGILState_Ensure).
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    assert aot.segment_runner(arguments) is not kernel.run_segment
    assert b"PyEval_SaveThread\x00" in aot.extension_path(aot.argument_kinds(arguments)).read_bytes()


def test_a_runs_kinds_are_those_of_its_arguments():
    # run_kernel looks at what the kernel writes once per process: it is made the same way every time.
    for config, overrides in ((FIG09, ()), (VARYING, ("robot.motors.delay_periods=3",))):
        arguments = kernel_arguments(config, "simulation.duration=0.01", *overrides)
        assert simulation.argument_kinds(arguments) == aot.argument_kinds(arguments)


def test_runs_make_their_arguments_of_one_kind():
    # Every shipped experiment (walks, speed changes, an impact, motors and sensors) gets the
    # module built for the first: one build serves a machine's runs.
    experiments = [
        p for p in CONFIGS.rglob("*.yaml") if not {"sweeps", "tune"} & set(p.parts) and p.name != "claims.yaml"
    ]
    assert len(experiments) >= 8
    kinds = {aot.argument_kinds(kernel_arguments(path, "simulation.duration=0.01")) for path in experiments}
    assert len(kinds) == 1


def test_arguments_of_another_kind_get_a_module_of_their_own():
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    plant, controller, *rest = arguments
    scaling, gains, table = controller
    paths = {aot.extension_path(aot.argument_kinds(arguments))}
    for other in (
        (scaling, gains, np.asfortranarray(table)),  # another layout
        (scaling, gains.astype(np.float32), table),  # another dtype
        (scaling, gains),  # another length
    ):
        paths.add(aot.extension_path(aot.argument_kinds((plant, other, *rest))))
    assert len(paths) == 4


def test_numbers_are_kinds_not_types():
    assert aot.argument_kinds((1.0, 2, True)) == aot.argument_kinds((np.float64(1.0), np.int64(2), np.bool_(True)))
    assert aot.argument_kinds((1.0,)) != aot.argument_kinds((1,))
    assert aot.argument_kinds(np.zeros((2, 3))) != aot.argument_kinds(np.zeros(6))
    assert aot.argument_kinds(np.zeros(3)) != aot.argument_kinds(np.zeros(6)[::2])


def built_module(arguments) -> Path:
    """The extension module for ``arguments`` in this machine's cache folder, built if it was not yet."""
    aot.segment_runner(arguments)
    return aot.extension_path(aot.argument_kinds(arguments))


def copying(module: Path, calls: list):
    """A stand-in for :func:`mlflc.aot.build` that copies ``module`` (a build done already) and its record."""

    def build(arguments, path, progress=None):
        calls.append(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(module.parent / aot.BUILT_NOTE, path.parent / aot.BUILT_NOTE)
        shutil.copy(module, path)
        return aot._intact(path)

    return build


def test_a_failed_build_warns_in_every_process_and_is_tried_again_later(monkeypatch, tmp_path):
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    module = built_module(arguments)
    calls = []

    def failing(arguments, path, progress=None):
        calls.append(path)
        raise OSError("No space left on device")

    monkeypatch.setattr(aot, "CACHE_FOLDER", str(tmp_path))
    monkeypatch.setattr(aot, "build", failing)
    monkeypatch.setattr(aot, "_runners", {})
    with pytest.warns(RuntimeWarning, match="No space left on device.*tried again after"):
        assert aot.segment_runner(arguments) is kernel.run_segment
    note = aot.extension_path(aot.argument_kinds(arguments)).parent / aot.FAILED_NOTE
    assert "OSError: No space left on device" in note.read_text()
    # Another process (a new table of runners) says so again, and does not try again yet.
    monkeypatch.setattr(aot, "_runners", {})
    with pytest.warns(RuntimeWarning, match="No space left on device.*delete .*build-failed.txt"):
        assert aot.segment_runner(arguments) is kernel.run_segment
    assert len(calls) == 1
    # Once the note is RETRY_AFTER old, a process builds again (the space is back), and the note goes.
    old = note.stat().st_mtime - aot.RETRY_AFTER
    os.utime(note, (old, old))
    monkeypatch.setattr(aot, "build", copying(module, calls))
    monkeypatch.setattr(aot, "_runners", {})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        runner = aot.segment_runner(arguments)
    assert runner is not kernel.run_segment and aot.build_of(runner)["kind"] == "ahead-of-time"
    assert len(calls) == 2 and not note.exists()


def test_a_run_through_the_dispatcher_is_the_same_walk(tmp_path):
    # MLFLC_AOT=0 is the other build: the same code, and the same walk over its first few steps.
    overrides = [f"simulation.duration={AGREEMENT_SECONDS}", "simulation.record_every=1"]
    script = (
        "import sys, numpy as np; from mlflc import simulate, load_config; "
        f"np.save(sys.argv[1], simulate(load_config({str(FIG09)!r}, {overrides!r})).q)"
    )
    runs = []
    for value in ("1", "0"):
        path = tmp_path / f"q-{value}.npy"
        subprocess.run([sys.executable, "-c", script, path], env={**os.environ, "MLFLC_AOT": value}, check=True)
        runs.append(np.load(path))
    assert runs[0].shape == runs[1].shape == (int(AGREEMENT_SECONDS / 1e-4) + 1, 3)
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=AGREEMENT_TOLERANCE)


def test_a_failed_build_without_a_note_is_tried_again_at_the_next_run(monkeypatch, tmp_path):
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    not_a_folder = tmp_path / "cache"
    not_a_folder.write_text("")
    monkeypatch.setattr(aot, "CACHE_FOLDER", str(not_a_folder))
    monkeypatch.setattr(aot, "_runners", {})
    with pytest.warns(RuntimeWarning) as caught:
        assert aot.segment_runner(arguments) is kernel.run_segment
    (message,) = [str(w.message) for w in caught]
    assert "NotADirectoryError" in message and message.endswith("the next run tries again")
    assert aot.FAILED_NOTE not in message


@pytest.mark.parametrize("damage", ["truncated", "foreign"])
def test_a_damaged_or_foreign_module_is_built_again(monkeypatch, tmp_path, damage):
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    module = built_module(arguments)
    calls = []
    monkeypatch.setattr(aot, "CACHE_FOLDER", str(tmp_path))
    monkeypatch.setattr(aot, "_runners", {})
    monkeypatch.setattr(aot, "build", copying(module, calls))
    path = aot.extension_path(aot.argument_kinds(arguments))
    path.parent.mkdir(parents=True)
    shutil.copy(module.parent / aot.BUILT_NOTE, path.parent / aot.BUILT_NOTE)
    if damage == "truncated":
        path.write_bytes(module.read_bytes()[:4096])
    else:  # another extension module, a loadable one
        shutil.copy(importlib.util.find_spec("_ctypes").origin, path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        runner = aot.segment_runner(arguments)
    assert calls == [path]
    assert runner is not kernel.run_segment
    assert path.read_bytes() == module.read_bytes()


def test_a_run_records_the_build_it_used(tmp_path):
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    key = built_module(arguments).parent.name.removeprefix("aot-")
    script = (
        "import sys; from mlflc.cli import main; "
        f"sys.argv = ['mlflc', '-q', 'run', {str(FIG09)!r}, 'simulation.duration=0.01', '--out', sys.argv[1]]; main()"
    )
    builds = {}
    for value in ("1", "0"):
        out = tmp_path / value
        env = {**os.environ, "MLFLC_AOT": value}
        subprocess.run([sys.executable, "-c", script, out], env=env, check=True, capture_output=True)
        (run,) = [path for path in out.iterdir() if not path.is_symlink()]  # not its latest- link
        builds[value] = json.loads((run / "meta.json").read_text())["kernel_build"]
        with h5py.File(run / "result.h5") as f:
            assert json.loads(f.attrs["kernel_build"]) == builds[value]
    assert builds["1"]["kind"] == "ahead-of-time" and builds["1"]["key"] == key
    assert builds["1"]["fastmath"] == builds["0"]["fastmath"] == sorted(FASTMATH_FLAGS)
    assert builds["0"] == {"kind": "jit", "cached": True, "fastmath": sorted(FASTMATH_FLAGS)}


def test_a_build_says_what_it_does_and_how_long_it_took(monkeypatch, tmp_path):
    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    module = built_module(arguments)

    def compile_by_copying(self):  # pycc's part (a minute or two on a first run), done already
        shutil.copy(module, Path(self.output_dir) / self.output_file)

    monkeypatch.setattr(CC, "compile", compile_by_copying)
    stream = io.StringIO()
    path = tmp_path / "aot-key" / module.name
    record = aot.build(arguments, path, progress.RunProgress("fig09", 0.01, stream))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith("fig09: kernel ready after ") and "building it ahead of time" in lines[0]
    assert lines[1].startswith("fig09: kernel built ahead of time in ") and lines[1].endswith(" s")
    assert record == aot._intact(path)
    assert record["key"] == "key" and record["sha256"] == hashlib.sha256(module.read_bytes()).hexdigest()
