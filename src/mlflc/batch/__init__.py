"""Batches of runs: variants of one experiment, on a local pool of worker processes or a Dask cluster.

==============  ================================================================
``variants``    variants of an experiment, derived and run in batches (the one engine)
``executors``   a local process pool or a Dask cluster, and the cores available
``workers``     the worker processes: the kernel loaded once, an end with their client
==============  ================================================================

Ensembles, sweeps, stability probes and ``mlflc reproduce`` run their variants here, through
:func:`mlflc.batch.variants.run_variants` or its :class:`~mlflc.batch.variants.VariantRunner`
(not imported with the package: the command line reads the executors' defaults at its start-up,
without numpy).
"""

from .executors import ExecutorError, WorkersLost, available_cores, make_executor

__all__ = ["ExecutorError", "WorkersLost", "available_cores", "make_executor"]
