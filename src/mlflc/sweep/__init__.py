"""``mlflc sweep-poles``: many controller designs of one experiment, in parallel, into one HDF5 file.

=============  ================================================================
``axes``       what an axis addresses and how its values are written
``spec``       the sweep spec: base experiment, axes, named designs (SweepPlan)
``store``      the sweep file: create, write rows in place, check before resuming
``runner``     designs as variants of the base (mlflc.batch), rows into the file as they arrive
``query``      reading the file: a metric's column, the best designs, one design
=============  ================================================================
"""

from .query import (
    SweepColumns,
    experiment_from_row,
    metric_column,
    poles_text,
    ranked_rows,
    read_columns,
    text,
    top_designs,
)
from .runner import SweepSummary, run_sweep
from .spec import Axis, SweepError, SweepPlan, load_spec, plan_from_data
from .store import KIND, MODES, open_sweep, output_paths

__all__ = [
    "KIND",
    "MODES",
    "Axis",
    "SweepColumns",
    "SweepError",
    "SweepPlan",
    "SweepSummary",
    "experiment_from_row",
    "load_spec",
    "metric_column",
    "open_sweep",
    "output_paths",
    "plan_from_data",
    "poles_text",
    "ranked_rows",
    "read_columns",
    "run_sweep",
    "text",
    "top_designs",
]
