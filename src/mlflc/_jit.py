"""The one place where mlflc's compiled code gets its numba options.

Every compiled function is decorated with :func:`jit`. Fast-math lets LLVM contract
multiply-adds (fused, rounded once) and replace divisions by multiplications with a reciprocal;
it also means that two builds may round differently, and the closed loop amplifies a rounding
difference with an e-folding time of a few milliseconds (README, "Reproducibility"). For
exact comparisons set ``MLFLC_FASTMATH=0`` before importing mlflc: the code is then compiled
with IEEE semantics and not cached (numba's on-disk cache does not key on the fast-math flags).

numba invalidates a cached function when its own source file changes, not when a helper it
calls (in another file) or a constant it froze does: after a ``git pull`` that changed only
``model.py``, the kernel would run its old machine code. So the cache lives in a folder of its
own for each version of the compiled modules' sources (:func:`cache_folder`).
"""

from __future__ import annotations

import hashlib
import os
import types
from contextlib import contextmanager
from pathlib import Path

from numba import config as numba_config
from numba import njit
from numba.core.dispatcher import Dispatcher

#: LLVM fast-math flags: fused multiply-add, reciprocal approximation, no signed zeros. Not
#: ``nnan``/``ninf``: a diverging run must see its NaN and infinities. Not ``reassoc``: sums keep
#: their written order, and LLVM no longer vectorizes the loops over the disturbance tables in
#: each of the twelve RK4 stages the kernel then held (36 vector loops that almost never run: a
#: third of its LLVM instructions, and a quarter of the bitcode each run parses to load it), at no
#: measured cost in speed.
FASTMATH_FLAGS = frozenset({"contract", "arcp", "nsz"})

#: Whether this process compiles with :data:`FASTMATH_FLAGS` (``MLFLC_FASTMATH=0`` turns it off).
FASTMATH = os.environ.get("MLFLC_FASTMATH", "1") != "0"

#: The modules the compiled code is made of: its functions, and the constants it freezes when it
#: compiles (tests/test_structure.py checks that every module they import from mlflc is here).
COMPILED_MODULES = (
    "_jit",
    "control",
    "elementary",
    "fuzzy",
    "gait",
    "integration",
    "kernel",
    "lemma3",
    "metrics",
    "model",
    "paper",
    "status",
)


def source_digest(package: Path = Path(__file__).parent) -> str:
    """SHA-256 of the sources of :data:`COMPILED_MODULES` in ``package`` (16 hex digits)."""
    digest = hashlib.sha256()
    for name in COMPILED_MODULES:
        digest.update((package / f"{name}.py").read_bytes())
    return digest.hexdigest()[:16]


def cache_folder() -> str:
    """numba's cache folder for this version of the compiled code's sources.

    ``mlflc-<source digest>`` under ``NUMBA_CACHE_DIR`` if it is set, else under the package's
    ``__pycache__``. A change to any compiled module gives a new folder, and a first run that
    compiles again (about a minute); the folders of older sources can be deleted.
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).parent / "__pycache__")
    return os.path.join(base, f"mlflc-{source_digest()}")


#: Where this process's entry points are cached.
CACHE_FOLDER = cache_folder()


@contextmanager
def _caching_into(folder: str):
    # numba's locator reads config.CACHE_DIR when a function is decorated, and keeps the path.
    previous = numba_config.CACHE_DIR
    numba_config.CACHE_DIR = folder
    try:
        yield
    finally:
        numba_config.CACHE_DIR = previous


def jit(function=None, *, entry: bool = False, inline: bool = False, nogil: bool = False):
    """``numba.njit`` with mlflc's options: NumPy error model, fast-math, on-disk cache of the entry points.

    Parameters
    ----------
    function : callable, optional
        The function to compile (the decorator may be used with or without arguments).
    entry : bool, optional
        Called from Python, not only from compiled code: its machine code is cached on disk, so
        that a process loads it instead of compiling it. A helper needs no cache of its own (its
        callers' cached code holds it); caching every helper made the cache 12 MB instead of
        1.4 MB, and cost each import a temporary file per function (numba's check that the cache
        folder is writable).
    inline : bool, optional
        Inline at numba's IR level into every caller (for small helpers of the hot loop,
        whose array arguments would otherwise cost reference counting at each call).
    nogil : bool, optional
        Release the GIL while the compiled code runs.
    """
    options = {
        "cache": FASTMATH and entry,
        "error_model": "numpy",
        "fastmath": set(FASTMATH_FLAGS) if FASTMATH else False,
        "nogil": nogil,
    }
    if inline:
        options["inline"] = "always"

    def compiled(python_function):
        with _caching_into(CACHE_FOLDER):
            return njit(**options)(python_function)

    return compiled if function is None else compiled(function)


_INTERPRETED: dict = {}


def interpreted(function):
    """The Python function behind a compiled one, calling the Python functions behind its callees.

    ``function.py_func`` alone would call the compiled versions of the functions it calls,
    and so start numba's compiler; this copy runs in the interpreter all the way down, with
    the same arithmetic (a process that uses the kernel built ahead of time needs no compiler).

    Parameters
    ----------
    function : numba dispatcher
        A function decorated with :func:`jit`.

    Returns
    -------
    callable
    """
    if function in _INTERPRETED:
        return _INTERPRETED[function]
    python = function.py_func
    namespace = dict(python.__globals__)
    copy = types.FunctionType(python.__code__, namespace, python.__name__, python.__defaults__, python.__closure__)
    _INTERPRETED[function] = copy
    for name, value in python.__globals__.items():
        if isinstance(value, Dispatcher):
            namespace[name] = interpreted(value)
    return copy
