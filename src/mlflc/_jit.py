"""The one place where mlflc's compiled code gets its numba options.

Every compiled function is decorated with :func:`jit`. Fast-math lets LLVM contract
multiply-adds and reassociate sums, which is worth about a third of the kernel's time; it
also means that two builds may round differently, and the closed loop amplifies a rounding
difference with an e-folding time of a few milliseconds (README, "Reproducibility"). For
exact comparisons set ``MLFLC_FASTMATH=0`` before importing mlflc: the code is then compiled
with IEEE semantics and not cached (numba's on-disk cache does not key on the fast-math flags).
"""

from __future__ import annotations

import os

from numba import njit

#: LLVM fast-math flags: fused multiply-add, reciprocal approximation, no signed zeros,
#: reassociation. Not ``nnan``/``ninf``: a diverging run must see its NaN and infinities.
FASTMATH_FLAGS = frozenset({"contract", "arcp", "nsz", "reassoc"})

#: Whether this process compiles with :data:`FASTMATH_FLAGS` (``MLFLC_FASTMATH=0`` turns it off).
FASTMATH = os.environ.get("MLFLC_FASTMATH", "1") != "0"


def jit(function=None, *, entry: bool = False, inline: bool = False, nogil: bool = False):
    """``numba.njit`` with mlflc's options: NumPy error model, fast-math, on-disk cache of the entry points.

    Parameters
    ----------
    function : callable, optional
        The function to compile (the decorator may be used with or without arguments).
    entry : bool, optional
        Called from Python, not only from compiled code: its machine code is cached on disk, so
        that a process loads it instead of compiling it. A helper needs no cache of its own (its
        callers' cached code holds it), and each cached function costs every process that imports
        it a temporary file (numba's check that the cache folder is writable), about 0.8 ms.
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
    decorator = njit(**options)
    return decorator if function is None else decorator(function)
