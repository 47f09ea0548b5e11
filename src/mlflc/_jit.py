"""The one place where mlflc's compiled code gets its numba options.

Every compiled function is decorated with :func:`jit`. Fast-math lets LLVM contract
multiply-adds (fused, rounded once) and replace divisions by multiplications with a reciprocal;
it also means that two builds may round differently, and the closed loop amplifies a rounding
difference with an e-folding time of a few milliseconds (the guide's "Reproducibility"). For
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
import re
import types
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any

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

#: The package whose modules the kernel is compiled from.
PACKAGE = Path(__file__).parent


#: An import statement: ``from <dots><module> import <names>`` (names in parentheses may span
#: lines) or ``import <modules>``.
_IMPORT = re.compile(
    r"^[ \t]*(?:from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)|import[ \t]+([^\n]*))", re.M
)


@cache
def kernel_sources(module: str = "kernel", package: Path = PACKAGE) -> dict[str, Path]:
    """The source files the kernel is compiled from, by module name: ``module`` and every module
    of ``package`` it imports, directly or through another (read from their import statements).

    A name imported from the package itself (``from . import x``) is a module where ``x.py``
    exists, else something ``__init__.py`` defines; a subpackage counts with all its files.
    Statements are found by their text, not parsed (a tenth of a second for every import of
    mlflc): one quoted in a docstring adds a file, which can only make the key stricter.
    """
    found: dict[str, Path] = {}
    pending = [module]
    while pending:
        name = pending.pop()
        if name in found:
            continue
        path = package / f"{name}.py"
        if not path.is_file():
            found[name] = package / name if (package / name).is_dir() else package / "__init__.py"
            continue
        found[name] = path
        for dots, source, names, modules in _IMPORT.findall(path.read_text(encoding="utf-8")):
            if dots == ".":
                pending.extend([source.split(".")[0]] if source else _names(names))
            elif not dots and source:
                pending.extend(_in_package(source, package))
            elif modules:
                for dotted in _names(modules):
                    pending.extend(_in_package(dotted, package))
    return dict(sorted(found.items()))


def _names(listed: str) -> list[str]:
    # "a, b as c" or "(a,\n b)" -> ["a", "b"], with a trailing comment dropped.
    text = listed.split("#")[0] if not listed.startswith("(") else listed
    return [part.split()[0] for part in text.strip("()").replace("\n", " ").split(",") if part.split()]


def _in_package(dotted: str, package: Path) -> list[str]:
    # An absolute import names a module of the package as "<package>.<module>...".
    head, _, rest = dotted.partition(".")
    return [rest.split(".")[0]] if head == package.name and rest else []


def sources_digest(package: Path = PACKAGE) -> str:
    """SHA-256 of :func:`kernel_sources` in ``package``, names and bytes (16 hex digits).

    Parameters
    ----------
    package : pathlib.Path, optional
        The folder of the mlflc package whose sources are digested (this one by default).

    Returns
    -------
    str
        The first 16 hex digits of the digest over each source file's module name, relative
        path and bytes.
    """
    digest = hashlib.sha256()
    for name, path in kernel_sources(package=package).items():
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for file in files:
            digest.update(f"{name}:{file.relative_to(package)}\0".encode())
            digest.update(file.read_bytes())
    return digest.hexdigest()[:16]


#: The modules the compiled code is made of, found from the kernel's imports: its functions, and the
#: constants it freezes when it compiles (tests/test_structure.py checks the list from the decorators).
COMPILED_MODULES = tuple(kernel_sources())


def cache_folder() -> str:
    """numba's cache folder for this version of the compiled code's sources.

    ``mlflc-<source digest>`` under ``NUMBA_CACHE_DIR`` if it is set, else under the package's
    ``__pycache__``. A change to any compiled module gives a new folder, and a first run that
    compiles again (about a minute); the folders of older sources can be deleted.
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).parent / "__pycache__")
    return os.path.join(base, f"mlflc-{sources_digest()}")


#: Where this process's entry points are cached.
CACHE_FOLDER = cache_folder()


@contextmanager
def _caching_into(folder: str):
    # numba's locator reads config.CACHE_DIR when a function is decorated, and keeps the path.
    # numba.config makes its settings at import, from the environment: its stubs do not declare them.
    previous = numba_config.CACHE_DIR  # type: ignore[attr-defined]
    numba_config.CACHE_DIR = folder  # type: ignore[attr-defined]
    try:
        yield
    finally:
        numba_config.CACHE_DIR = previous  # type: ignore[attr-defined]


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
    options: dict[str, Any] = {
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
