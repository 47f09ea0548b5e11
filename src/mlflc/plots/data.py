"""What the figures read: a run (:class:`mlflc.run.Run`, from memory or from its file) and sweep files.

:func:`load_run` reads every series of a ``result.h5`` and its resolved experiment, so that the
figure functions never touch HDF5 and a damaged file fails once, here, with a
:class:`mlflc.results.ResultFileError` the user can read.
"""

from __future__ import annotations

from ..run import Run
from ..storage import file_kind
from ..sweep import KIND as SWEEP_KIND

#: Metrics the figures and tables cannot do without.
REQUIRED_METRICS = ("performance_index",)


def is_sweep_file(path) -> bool:
    """Whether ``path`` is an HDF5 file whose root attribute ``kind`` is ``mlflc-sweep``.

    Parameters
    ----------
    path : str or Path
        Any path; a directory or a file that is not HDF5 is not a sweep file.
    """
    return file_kind(path) == SWEEP_KIND


def load_run(path) -> Run:
    """Read a run directory or ``result.h5`` for drawing: completely, a diverged run as far as it can be drawn.

    Parameters
    ----------
    path : str or Path
        A run directory or its ``result.h5``.

    Returns
    -------
    mlflc.run.Run

    Raises
    ------
    mlflc.results.ResultFileError
        Missing, partial, damaged or not a run file (:meth:`mlflc.run.Run.load`), or without a metric
        the figures need; the message names the file and the dataset.
    """
    return Run.load(path, REQUIRED_METRICS).drawable()
