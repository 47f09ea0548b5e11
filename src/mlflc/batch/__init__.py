"""Where batches of runs go: a local pool of worker processes, or a Dask cluster.

==============  ================================================================
``executors``   a local process pool or a Dask cluster, and the cores available
``workers``     the worker processes: the kernel loaded once, an end with their client
==============  ================================================================

Ensembles, sweeps, stability probes and ``mlflc reproduce`` send their runs here.
"""

from .executors import ExecutorError, WorkersLost, available_cores, make_executor

__all__ = ["ExecutorError", "WorkersLost", "available_cores", "make_executor"]
