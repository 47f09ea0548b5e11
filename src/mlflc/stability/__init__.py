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

from .analysis import StabilityResult, analyze, verdict
from .disturbances import OUTCOMES, BasinResult, PushResult
from .fixed_point import MapFailure
from .options import BasinOptions, PushOptions, StabilityError, StabilityOptions, check_experiment, parse_basin
from .store import KIND, is_stability_file, output_path, read_stability, write_stability

__all__ = [
    "KIND",
    "OUTCOMES",
    "BasinOptions",
    "BasinResult",
    "MapFailure",
    "PushOptions",
    "PushResult",
    "StabilityError",
    "StabilityOptions",
    "StabilityResult",
    "analyze",
    "check_experiment",
    "is_stability_file",
    "output_path",
    "parse_basin",
    "read_stability",
    "verdict",
    "write_stability",
]
