"""The kernel built ahead of time (mlflc.aot): it is the kernel, runs start without numba's compiler,
and wherever it cannot serve, numba's dispatcher does."""

import os
import shutil
import subprocess
import sys
import sysconfig
import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import CONFIGS, FIG09, VARYING
from mlflc import aot, kernel, simulation
from mlflc.config import load_config

#: The C compiler that builds Python's extensions here (pycc's, through setuptools), and their header.
COMPILER = (sysconfig.get_config_var("CC") or "cc").split()[0]
PYTHON_H = Path(sysconfig.get_paths()["include"]) / "Python.h"

pytestmark = [
    pytest.mark.skipif(not aot.ENABLED, reason="MLFLC_AOT=0 or MLFLC_FASTMATH=0: runs use the dispatcher"),
    pytest.mark.skipif(shutil.which(COMPILER) is None, reason=f"no {COMPILER}: runs use the dispatcher"),
    pytest.mark.skipif(not PYTHON_H.exists(), reason=f"no {PYTHON_H}: runs use the dispatcher"),
]

#: Simulated time over which the extension and the dispatcher must agree, s. They are two builds
#: and may round differently (README, "Reproducibility"); a rounding grows e-fold in about 5 ms.
AGREEMENT_SECONDS = 0.02
AGREEMENT_TOLERANCE = 1e-9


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
    state, record = built[6], built[10]
    assert state[kernel.ST_STEPS_TAKEN] == arguments[4].n_total
    np.testing.assert_allclose(state, jitted[6], rtol=0, atol=AGREEMENT_TOLERANCE)
    for ours, theirs in zip(record, jitted[10]):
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


def test_runs_make_their_arguments_of_one_kind():
    # Every shipped experiment (walks, speed changes, an impact, motors and sensors) gets the
    # module built for the first: one build serves a machine's runs.
    experiments = [p for p in CONFIGS.rglob("*.yaml") if "sweeps" not in p.parts and p.name != "claims.yaml"]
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


def test_a_failed_build_warns_once_and_runs_on_the_dispatcher(monkeypatch, tmp_path):
    calls = []

    def failing(arguments, path):
        calls.append(path)
        raise OSError("no C compiler")

    monkeypatch.setattr(aot, "CACHE_FOLDER", str(tmp_path))
    monkeypatch.setattr(aot, "build", failing)
    monkeypatch.setattr(aot, "_runners", {})
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        assert aot.segment_runner(arguments) is kernel.run_segment
    note = aot.extension_path(aot.argument_kinds(arguments)).parent / aot.FAILED_NOTE
    assert "OSError: no C compiler" in note.read_text()
    # Another process (a new table of runners) does not try again, and says nothing.
    monkeypatch.setattr(aot, "_runners", {})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert aot.segment_runner(arguments) is kernel.run_segment
    assert len(calls) == 1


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


def test_a_module_that_does_not_load_warns_and_runs_on_the_dispatcher(monkeypatch, tmp_path):
    monkeypatch.setattr(aot, "CACHE_FOLDER", str(tmp_path))
    monkeypatch.setattr(aot, "_runners", {})
    arguments = kernel_arguments(FIG09, "simulation.duration=0.01")
    path = aot.extension_path(aot.argument_kinds(arguments))
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a shared library")
    with pytest.warns(RuntimeWarning, match="ImportError"):
        assert aot.segment_runner(arguments) is kernel.run_segment
