"""The kernel built ahead of time: a CPython extension module, so that a run need not start numba's compiler.

Any process that calls a numba function, even one numba loads from its on-disk cache, first
loads numba's typing and lowering registries: about 0.14 s here, a quarter of what a short
``mlflc run`` costs (README, "Speed"). ``numba.pycc`` links :func:`mlflc.kernel.run_segment`,
as numba compiles it with mlflc's options (:mod:`mlflc._jit`), into an extension module that
a process imports in a millisecond. :func:`segment_runner` gives a call's arguments the
function that runs the kernel on them:

====================  ====================================================================
the extension module  built on a machine's first run, a few seconds after numba's compile
                      of the kernel, into the cache folder (:data:`mlflc._jit.CACHE_FOLDER`):
                      one for each numba version, CPU and kind of arguments
numba's dispatcher    with ``MLFLC_FASTMATH=0`` (the exact comparisons), with
                      ``MLFLC_AOT=0``, or where the build failed (no C compiler, or a numba
                      without pycc: a warning says why, once)
====================  ====================================================================

The module and the dispatcher are two builds of the same code, and they may round differently
(README, "Reproducibility"): where the module can be built, every run uses it. It trusts its
arguments: an array of another dtype, dimension or layout, or a tuple of another length, would
be read as if it were right. So each call's arguments choose the module built for their kinds
(:func:`argument_kinds`, about 30 µs a call); runs make their arguments of one kind, and other
kinds (from a script's own arrays, say) get a build of their own. numba has marked pycc pending
deprecation since 0.57, and its wrapper is made to release the GIL through a private part of it
(:func:`_exports_releasing_the_gil`): should either go, the build fails and runs use the
dispatcher.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import tempfile
import warnings
from contextlib import contextmanager, suppress
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numba import config as numba_config

from . import kernel
from ._jit import CACHE_FOLDER, FASTMATH

#: The extension module's name (its file is ``MODULE_NAME`` + Python's extension suffix).
MODULE_NAME = "mlflc_kernel"

#: Whether runs use the extension module (``MLFLC_AOT=0`` or ``MLFLC_FASTMATH=0`` turns it off).
ENABLED = FASTMATH and os.environ.get("MLFLC_AOT", "1") != "0"

#: Written beside a build that failed, with the reason: later processes use the dispatcher
#: without trying again (delete the folder to try again).
FAILED_NOTE = "build-failed.txt"

#: The function that runs a segment, for each kind of arguments this process has seen.
_runners: dict = {}


def argument_kinds(value):
    """What the extension module's signature fixes about ``value``, an argument of the kernel.

    Arrays by dtype, dimensions, C-contiguity and writeability; tuples (named ones by name)
    item by item; numbers as ``"bool"``, ``"int"`` or ``"float"`` (the module converts a number
    to the type it expects).
    """
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.ndim, value.flags.c_contiguous, value.flags.writeable)
    if isinstance(value, tuple):
        return (type(value).__name__, *map(argument_kinds, value))
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (float, np.floating)):
        return "float"
    return type(value).__name__


def segment_runner(arguments: tuple):
    """The function that runs the kernel on ``arguments``, those of :func:`mlflc.kernel.run_segment`.

    The extension module's, built first if this machine has none for their kinds, or numba's
    dispatcher (see the module docstring), which loads its machine code on its first call.
    """
    if not ENABLED:
        return kernel.run_segment
    kinds = argument_kinds(arguments)
    runner = _runners.get(kinds)
    if runner is None:
        runner = _runners[kinds] = _extension_runner(arguments, kinds)
    return runner


def extension_path(kinds) -> Path:
    """Where the extension module for arguments of ``kinds`` is, or goes, on this machine."""
    key = hashlib.sha256(repr((_build_key(), kinds)).encode()).hexdigest()[:16]
    return Path(CACHE_FOLDER) / f"aot-{key}" / (MODULE_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])


@cache
def _build_key() -> tuple:
    """What a build depends on besides the kernel's sources (which key :data:`CACHE_FOLDER`).

    numba's version, the CPU the module is compiled for (as numba's own cache keys it), and this
    module's source: the exported function and how it is built.
    """
    import llvmlite.binding as llvm
    import numba

    return (
        numba.__version__,
        _cpu_name() or llvm.get_host_cpu_name(),
        getattr(numba_config, "CPU_FEATURES", None) or llvm.get_host_cpu_features().flatten(),
        hashlib.sha256(Path(__file__).read_bytes()).hexdigest(),
    )


def _cpu_name() -> str | None:
    """The CPU numba compiles for when it is not this machine's (``NUMBA_CPU_NAME``, for a cache shared by several)."""
    return getattr(numba_config, "CPU_NAME", None)


def _extension_runner(arguments: tuple, kinds):
    path = extension_path(kinds)
    failed = path.parent / FAILED_NOTE
    try:
        if not path.exists():
            if failed.exists():
                return kernel.run_segment
            build(arguments, path)
        return load(path).run_segment
    except Exception as exc:  # whatever the toolchain or the loader raises: the dispatcher runs the same code
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())  # one line
        with suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
            failed.write_text(reason + "\n", encoding="utf-8")
        warnings.warn(
            f"mlflc could not build its kernel ahead of time ({reason}); runs use numba's JIT, "
            f"which adds about 0.15 s to each process's start (see {failed})",
            RuntimeWarning,
            stacklevel=3,
        )
        return kernel.run_segment


def load(path: Path):
    """Import the extension module at ``path``."""
    loader = importlib.machinery.ExtensionFileLoader(MODULE_NAME, str(path))
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path, loader=loader)
    if spec is None:
        raise ImportError(f"{path} is not an extension module")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def build(arguments: tuple, path: Path) -> None:
    """Compile the extension module for arguments of the types of ``arguments`` into ``path``.

    The module appears at ``path`` whole or not at all (another process may be building it too).
    """
    import numba
    from numba.core.errors import NumbaPendingDeprecationWarning

    path.parent.mkdir(parents=True, exist_ok=True)  # before any compiling: a folder we cannot write fails at once
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC
        from numba.pycc import compiler as pycc_compiler

    types = tuple(numba.typeof(a) for a in arguments)
    kernel.run_segment.compile(types)
    signature = next(s for s in kernel.run_segment.nopython_signatures if s.args == types)
    with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
        module = CC(MODULE_NAME)
        module.output_dir = scratch
        module.target_cpu = _cpu_name() or "host"
        module.export("run_segment", signature)(_run_segment)
        with _exports_releasing_the_gil(pycc_compiler):
            module.compile()
        os.replace(Path(scratch) / module.output_file, path)


def _run_segment(
    plant, controller, schedule, omega, options, disturbances, state, acc, delay_line, rng, record, steps, k_stop
):
    # What the module exports. pycc compiles this call with its own options, the kernel it calls with mlflc's.
    return kernel.run_segment(
        plant, controller, schedule, omega, options, disturbances, state, acc, delay_line, rng, record, steps, k_stop
    )


@contextmanager
def _exports_releasing_the_gil(pycc_compiler: Any):
    """Compile pycc's exported functions with numba's ``release_gil`` flag, as the kernel's ``nogil`` asks.

    pycc compiles them with default flags, which hold the GIL through the call (threads, a Dask
    worker's among them, would run one kernel at a time), and it has no option to change that.
    """
    plain = pycc_compiler.Flags

    class Flags(pycc_compiler.Flags):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True

    pycc_compiler.Flags = Flags
    try:
        yield
    finally:
        pycc_compiler.Flags = plain
