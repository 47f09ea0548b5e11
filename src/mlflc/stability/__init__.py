"""Gait stability as walking researchers measure it: ``mlflc stability``.

The Poincaré section is the state just after each support exchange, in the new support
frame; the Poincaré map P runs one step of the closed loop from such a state (E22).

=================  ===================================================================
``fixed_point``    any step map: its roughness, its fixed point (Newton or the mean of
                   settled steps), the scaled units (numpy only)
``intervals``      the jackknife's variance and Student-t interval over sub-ensembles
``estimators``     any step map: Jacobian by finite differences and by least squares
                   (numpy only)
``spectrum``       a Jacobian estimate's multipliers and their interval, the decay check
                   (numpy only)
``search``         the largest disturbance survived: k-section on a batch predicate
``gait_map``       the biped's map and walks on the kernel, in this process or on an executor
``defaults``       the defaults of every option, for the library and the command line
``options``        what an analysis is asked to do, checked before anything runs
``disturbances``   push recovery, the largest payload and touchdown force, a basin slice
``analysis``       :func:`analyze`: every measurement of one experiment
``store``          the stability file (HDF5, netCDF-readable, ``kind = "mlflc-stability"``)
=================  ===================================================================

From Python::

    from mlflc import load_config, stability
    result = stability.analyze(load_config("configs/paper/fig09_small_error.yaml"))
    result.claim()        # "fig09_small_error: orbitally stable, max |λ| = … (95 % interval …)"
    result.multipliers_fit.values, result.multipliers_fd.values
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

#: Where each public name is defined. The package loads a module when one of its names is first
#: used, so that ``mlflc stability``'s options can read :mod:`.defaults` at the command line's
#: start-up without loading numpy, the configuration models and the analysis.
_DEFINED_IN = {
    "KIND": "store",
    "OUTCOMES": "disturbances",
    "BasinOptions": "options",
    "BasinResult": "disturbances",
    "MapFailure": "fixed_point",
    "PushOptions": "options",
    "PushResult": "disturbances",
    "StabilityError": "options",
    "StabilityOptions": "options",
    "StabilityResult": "analysis",
    "analyze": "analysis",
    "check_experiment": "options",
    "is_stability_file": "store",
    "output_path": "store",
    "parse_basin": "options",
    "read_stability": "store",
    "verdict": "analysis",
    "write_stability": "store",
}

__all__ = sorted(_DEFINED_IN)

if TYPE_CHECKING:
    from .analysis import StabilityResult, analyze, verdict  # noqa: F401
    from .disturbances import OUTCOMES, BasinResult, PushResult  # noqa: F401
    from .fixed_point import MapFailure  # noqa: F401
    from .options import BasinOptions, PushOptions, StabilityError, StabilityOptions, check_experiment, parse_basin  # noqa: F401
    from .store import KIND, is_stability_file, output_path, read_stability, write_stability  # noqa: F401


def __getattr__(name: str):
    """A public name, from the module that defines it, or a submodule, loaded on first use."""
    if name in _DEFINED_IN:
        value = getattr(import_module(f".{_DEFINED_IN[name]}", __name__), name)
    else:
        try:
            value = import_module(f".{name}", __name__)
        except ModuleNotFoundError:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
