"""The kernel built ahead of time: a CPython extension module, so that a run need not start numba's compiler.

Any process that calls a numba function, even one numba loads from its on-disk cache, first
loads numba's typing and lowering registries: about 0.14 s here, a quarter of what a short
``mlflc run`` costs (the guide's "Speed"). ``numba.pycc`` links :func:`mlflc.kernel.run_segment`,
as numba compiles it with mlflc's options (:mod:`mlflc._jit`), into an extension module that
a process imports in a millisecond. :func:`segment_runner` gives a call's arguments the
function that runs the kernel on them, and :func:`build_of` says which build that is:

====================  ====================================================================
the extension module  built on a machine's first run, after numba's compile of the kernel,
                      into the cache folder (:data:`mlflc._jit.CACHE_FOLDER`): one for each
                      version of the kernel's sources (:func:`mlflc._jit.kernel_sources`), numba version,
                      CPU and kind of arguments. A module whose bytes are not those its build
                      recorded (:data:`BUILT_NOTE`: damaged, or another's) is built again.
numba's dispatcher    with ``MLFLC_FASTMATH=0`` (the exact comparisons), with
                      ``MLFLC_AOT=0``, or where the build failed (no C compiler, a full disk,
                      or a numba without pycc): a warning in every such process says why, and
                      the build is tried again :data:`RETRY_AFTER` s after it failed
====================  ====================================================================

The module and the dispatcher are two builds of the same code, and they may round differently
(the guide's "Reproducibility"): where the module can be built, every run uses it. It trusts its
arguments: an array of another dtype, dimension or layout, or a tuple of another length, would
be read as if it were right. So each call's arguments choose the module built for their kinds
(:func:`argument_kinds`, about 30 µs a call); runs make their arguments of one kind, and other
kinds (from a script's own arrays, say) get a build of their own. numba has marked pycc pending
deprecation since 0.57, and its wrapper is made to release the GIL through a private part of it
(:func:`_exports_releasing_the_gil`): should either go, the build fails and runs use the
dispatcher.

numba's own cache of the compiled functions is guarded here too, through its dispatchers'
private ``_cache`` (numba has no public way): where the cache folder cannot be written, numba
would silently cache in another folder keyed on each function's own file alone, and run the
old machine code after a change to another of the kernel's sources; those functions are not
cached then (:data:`UNCACHED`). A cache file that cannot be read (truncated, damaged) counts
as a miss: the function is compiled again and its cache rewritten (:class:`_CheckedCache`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import inspect
import json
import os
import tempfile
import time
import warnings
from contextlib import contextmanager, suppress
from datetime import UTC, datetime
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numba import config as numba_config
from numba.core.caching import NullCache
from numba.core.dispatcher import Dispatcher

from . import kernel
from ._jit import CACHE_FOLDER, FASTMATH, kernel_sources, sources_digest
from .storage import OutputError, check_output_folder, storage_reason

#: The extension module's name (its file is ``MODULE_NAME`` + Python's extension suffix).
MODULE_NAME = "mlflc_kernel"

#: Whether runs use the extension module (``MLFLC_AOT=0`` or ``MLFLC_FASTMATH=0`` turns it off).
ENABLED = FASTMATH and os.environ.get("MLFLC_AOT", "1") != "0"

#: Written beside a build that failed, with the reason (its time is the file's): until
#: :data:`RETRY_AFTER` s later, processes use the dispatcher without trying again (delete it to
#: try at once).
FAILED_NOTE = "build-failed.txt"

#: How long after a failed build it is tried again, s: the cause (a full disk, a missing
#: compiler) may have gone, and a build that fails again costs a run about a minute.
RETRY_AFTER = 3600.0

#: Written beside a module when it is built: its key, the SHA-256 of its bytes, when and how
#: fast it was built.
BUILT_NOTE = "build.json"


#: The function that runs a segment, for each kind of arguments this process has seen.
_runners: dict = {}

#: Which build each of :data:`_runners` is (:func:`build_of`).
_builds: dict = {}


class _CheckedCache:
    """numba's cache of one function, where a file that cannot be read is a miss, not an error,
    and one that cannot be written is not cached.

    numba unpickles its cache files unchecked, so a truncated one (a full disk, a killed
    process) raises on every later load. Here the function's index is emptied, one warning says
    so, and numba compiles the function again and saves it over the damaged file. A save that
    fails (a full disk) would fail the call after its compile; here a warning says so and the
    call goes on with the code compiled in this process.
    """

    def __init__(self, cache, name: str):
        self._cache, self._name = cache, name

    def __getattr__(self, attribute):
        return getattr(self._cache, attribute)

    def load_overload(self, sig, target_context):
        try:
            return self._cache.load_overload(sig, target_context)
        except Exception as exc:  # whatever unpickling or rebuilding damaged bytes raises
            self._cache.flush()
            warnings.warn(
                f"numba's cache of {self._name} in {self._cache.cache_path} could not be read "
                f"({_one_line(exc)}); it is compiled again",
                RuntimeWarning,
                stacklevel=2,
            )
            return None

    def save_overload(self, sig, data):
        try:
            self._cache.save_overload(sig, data)
        except OSError as exc:
            warnings.warn(
                f"numba could not cache {self._name} in {self._cache.cache_path} ({storage_reason(exc)}); "
                "it is compiled again in the next process",
                RuntimeWarning,
                stacklevel=2,
            )


def _cached_dispatchers() -> list:
    """The numba functions of :func:`mlflc._jit.kernel_sources` that have an on-disk cache."""
    found: dict[int, Any] = {}
    for name in kernel_sources():
        module = importlib.import_module(f"{__package__}.{name}")
        for value in vars(module).values():
            if isinstance(value, Dispatcher) and value._cache.cache_path is not None:  # type: ignore[attr-defined]
                found[id(value)] = value
    return list(found.values())


def _guard_numba_cache() -> str | None:
    """Check every cached function of the kernel's sources (see the module docstring); return why
    they are not cached, if they are not."""
    astray = False
    for dispatcher in _cached_dispatchers():
        if Path(dispatcher._cache.cache_path).is_relative_to(CACHE_FOLDER):
            if not isinstance(dispatcher._cache, _CheckedCache):
                dispatcher._cache = _CheckedCache(dispatcher._cache, dispatcher.py_func.__qualname__)
        else:
            astray = True
            dispatcher._cache = NullCache()
    if not astray:
        return None
    try:
        check_output_folder(CACHE_FOLDER, "numba's cache folder")
    except OutputError as exc:
        return str(exc)
    return f"numba's cache folder {CACHE_FOLDER} could not be written when mlflc was imported"


#: Why numba does not cache the kernel in this process (None: it does).
UNCACHED = _guard_numba_cache()


#: ``dtype.str`` of NumPy's own dtypes, by identity: they are singletons, and ``dtype.str`` is
#: made afresh at each access, for each of the kernel's arrays.
_DTYPE_TEXT = {id(np.dtype(t)): np.dtype(t).str for t in (np.float64, np.int64, np.uint64, np.int8, np.bool_)}
#: The kinds of the number types the kernel is given (others are found by :func:`isinstance`).
_NUMBER_KINDS = {bool: "bool", np.bool_: "bool", int: "int", np.int64: "int", float: "float", np.float64: "float"}


def argument_kinds(value):
    """What the extension module's signature fixes about ``value``, an argument of the kernel.

    Arrays by dtype, dimensions, C-contiguity and writeability; tuples (named ones by name)
    item by item; numbers as ``"bool"``, ``"int"`` or ``"float"`` (the module converts a number
    to the type it expects).

    Parameters
    ----------
    value : object
        An argument of :func:`mlflc.kernel.run_segment`, or a tuple of them.

    Returns
    -------
    tuple or str
        A hashable description: equal for arguments the same extension module accepts.
    """
    # Numbers looked up by exact type first: a run computes this for every one of the kernel's values.
    kind = type(value)
    if kind in _NUMBER_KINDS:
        return _NUMBER_KINDS[kind]
    if isinstance(value, np.ndarray):
        flags, dtype = value.flags, value.dtype
        return (_DTYPE_TEXT.get(id(dtype)) or dtype.str, value.ndim, flags.c_contiguous, flags.writeable)
    if isinstance(value, tuple):
        return (kind.__name__, *map(argument_kinds, value))
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (float, np.floating)):
        return "float"
    return type(value).__name__


def segment_runner(arguments: tuple, progress=None, kinds=None):
    """The function that runs the kernel on ``arguments``, those of :func:`mlflc.kernel.run_segment`.

    The extension module's, built first if this machine has none for their kinds, or numba's
    dispatcher (see the module docstring), which loads its machine code on its first call.
    ``progress`` is told about a build (:func:`build`).

    Parameters
    ----------
    arguments : tuple
        The arguments of :func:`mlflc.kernel.run_segment`.
    progress : object, optional
        A :class:`mlflc.progress.RunProgress` or anything with its ``building`` and ``built``
        methods; None to say nothing.
    kinds : tuple, optional
        :func:`argument_kinds` of ``arguments``, where the caller knows them.

    Returns
    -------
    callable
        The runner, called with ``*arguments``; the same one for every later call with
        arguments of the same kinds.
    """
    kinds = argument_kinds(arguments) if kinds is None else kinds
    runner = _runners.get(kinds)
    if runner is None:
        runner, build = _extension_runner(arguments, kinds, progress) if ENABLED else _dispatcher(None)
        _runners[kinds], _builds[runner] = runner, build
    return runner


def build_of(runner) -> dict:
    """Which build ``runner`` (one of :func:`segment_runner`'s) is, for a result's record.

    ``kind`` ``"ahead-of-time"`` with the module's ``key`` (its folder's), ``sha256`` and when
    and how fast it was built, or ``"jit"`` (numba's dispatcher) with ``cached`` (whether numba
    caches it on disk); and ``fastmath``, the LLVM fast-math flags it was compiled with (none:
    IEEE arithmetic).

    Parameters
    ----------
    runner : callable
        A runner :func:`segment_runner` returned.

    Returns
    -------
    dict
        The build's record, as above.
    """
    return _builds[runner]


def extension_path(kinds) -> Path:
    """Where the extension module for arguments of ``kinds`` is, or goes, on this machine.

    Parameters
    ----------
    kinds : tuple
        :func:`argument_kinds` of the kernel's arguments.

    Returns
    -------
    pathlib.Path
        The module's file, in a folder of the cache named by a digest of ``kinds`` and of
        what the build depends on (the kernel's sources, numba's version, the CPU, the flags).
    """
    key = hashlib.sha256(repr((_build_key(), kinds)).encode()).hexdigest()[:16]
    return Path(CACHE_FOLDER) / f"aot-{key}" / (MODULE_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])


@cache
def _build_key() -> tuple:
    """What a build depends on: the kernel's sources, numba's version, the CPU the module is
    compiled for (as numba's own cache keys it), and this module's source (the exported function
    and how it is built)."""
    import llvmlite.binding as llvm
    import numba

    return (
        sources_digest(),
        numba.__version__,
        _cpu_name() or llvm.get_host_cpu_name(),
        getattr(numba_config, "CPU_FEATURES", None) or llvm.get_host_cpu_features().flatten(),
        hashlib.sha256(Path(__file__).read_bytes()).hexdigest(),
    )


def _cpu_name() -> str | None:
    """The CPU numba compiles for when it is not this machine's (``NUMBA_CPU_NAME``, for a cache shared by several)."""
    return getattr(numba_config, "CPU_NAME", None)


def _fastmath() -> list[str]:
    from ._jit import FASTMATH_FLAGS

    return sorted(FASTMATH_FLAGS) if FASTMATH else []


def _one_line(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _dispatcher(why: str | None) -> tuple:
    """numba's dispatcher and its record, after one warning that says ``why`` runs do not use the
    extension module (where they should) and why numba does not cache the kernel (where it does not)."""
    problems = [why] if why else []
    if UNCACHED:
        problems.append(
            f"{UNCACHED}: the kernel is compiled anew in each process, not cached "
            "(set NUMBA_CACHE_DIR to a folder you can write)"
        )
    if problems:
        warnings.warn("; ".join(problems), RuntimeWarning, stacklevel=4)
    return kernel.run_segment, {"kind": "jit", "cached": FASTMATH and UNCACHED is None, "fastmath": _fastmath()}


def _intact(path: Path) -> dict | None:
    """The record of the module at ``path`` (:data:`BUILT_NOTE`) if its bytes are those it records."""
    try:
        record = json.loads((path.parent / BUILT_NOTE).read_text(encoding="utf-8"))
        intact = record["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return record if intact else None


def _extension_runner(arguments: tuple, kinds, progress) -> tuple:
    path = extension_path(kinds)
    failed = path.parent / FAILED_NOTE
    try:
        record = _intact(path)
        if record is None:
            with suppress(OSError):
                since = failed.stat().st_mtime
                if time.time() - since < RETRY_AFTER:
                    reason = failed.read_text(encoding="utf-8").strip()
                    return _dispatcher(_failed_message(reason, failed, since))
            record = build(arguments, path, progress)
            failed.unlink(missing_ok=True)
        return load(path).run_segment, record
    except Exception as exc:  # whatever the toolchain or the loader raises: the dispatcher runs the same code
        reason = _one_line(exc)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            failed.write_text(reason + "\n", encoding="utf-8")
            return _dispatcher(_failed_message(reason, failed, failed.stat().st_mtime))
        except OSError:  # no note: the next process tries again
            return _dispatcher(_failed_message(reason))


def _failed_message(reason: str, note: Path | None = None, since: float | None = None) -> str:
    """The warning for a build that failed: ``reason``, and when it is tried again (``note`` written at ``since``)."""

    def utc(moment: float) -> str:
        return datetime.fromtimestamp(moment, UTC).strftime("%Y-%m-%d %H:%M UTC")

    again = "the next run tries again"
    if note is not None and since is not None:
        again = f"it is tried again after {utc(since + RETRY_AFTER)}, or at the next run if you delete {note}"
    when = f" at {utc(since)}" if since is not None else ""
    return (
        f"mlflc could not build its kernel ahead of time{when} ({reason}); runs use numba's JIT, "
        f"which adds about 0.15 s to each process's start; {again}"
    )


def load(path: Path):
    """Import the extension module at ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The module's file.

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    ImportError
        If ``path`` is not an extension module.
    """
    loader = importlib.machinery.ExtensionFileLoader(MODULE_NAME, str(path))
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path, loader=loader)
    if spec is None:
        raise ImportError(f"{path} is not an extension module")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def build(arguments: tuple, path: Path, progress=None) -> dict:
    """Compile the extension module for arguments of the types of ``arguments`` into ``path``; return its record.

    The module appears at ``path`` whole or not at all (another process may be building it
    too), and then its record (:data:`BUILT_NOTE`). ``progress``, if it has them, is told when
    numba's compile of the kernel is done and pycc's build starts (``building(seconds)``), and
    when the build is done (``built(seconds)``).

    Parameters
    ----------
    arguments : tuple
        The arguments of :func:`mlflc.kernel.run_segment` whose types the module is built for.
    path : pathlib.Path
        Where the module goes (:func:`extension_path`).
    progress : object, optional
        Told about the build's stages as above; None to say nothing.

    Returns
    -------
    dict
        The build's record (:data:`BUILT_NOTE`).
    """
    import numba
    from numba.core.errors import NumbaPendingDeprecationWarning

    path.parent.mkdir(parents=True, exist_ok=True)  # before any compiling: a folder we cannot write fails at once
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC
        from numba.pycc import compiler as pycc_compiler

    started = time.monotonic()
    types = tuple(numba.typeof(a) for a in arguments)
    kernel.run_segment.compile(types)
    signature = next(s for s in kernel.run_segment.nopython_signatures if s.args == types)
    compiled = time.monotonic()
    _tell(progress, "building", compiled - started)
    with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
        module = CC(MODULE_NAME)
        module.output_dir = scratch
        module.target_cpu = _cpu_name() or "host"
        module.export("run_segment", signature)(_forwarding(kernel.run_segment))
        with _exports_releasing_the_gil(pycc_compiler):
            module.compile()
        built = Path(scratch) / module.output_file
        record = {
            "kind": "ahead-of-time",
            "key": path.parent.name.removeprefix("aot-"),
            "sha256": hashlib.sha256(built.read_bytes()).hexdigest(),
            "fastmath": _fastmath(),
            "built_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "build_seconds": round(time.monotonic() - compiled, 1),
        }
        (Path(scratch) / BUILT_NOTE).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        os.replace(built, path)
        os.replace(Path(scratch) / BUILT_NOTE, path.parent / BUILT_NOTE)
    _tell(progress, "built", time.monotonic() - compiled)
    return record


def _tell(progress, event: str, seconds: float) -> None:
    notice = getattr(progress, event, None)
    if notice is not None:
        notice(seconds)


def _forwarding(dispatcher: Dispatcher):
    """A plain function of ``dispatcher``'s own parameters that calls it: what the module exports.

    pycc compiles the exported function with its own options, and the kernel it calls with
    mlflc's. The function is written from the kernel's signature, so that the kernel's
    parameters are listed once, in :func:`mlflc.kernel.run_segment`.
    """
    names = ", ".join(inspect.signature(dispatcher.py_func).parameters)
    namespace = {"kernel_function": dispatcher}
    exec(f"def run_segment({names}):\n    return kernel_function({names})\n", namespace)
    return namespace["run_segment"]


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
