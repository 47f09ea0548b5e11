"""Where a run's stored rows go in memory: arrays that grow with the rows (for :func:`mlflc.simulation.simulate`).

A *sink* is anything with ``append_series(chunk)``, ``append_steps(rows)`` and a
``records_series`` flag: :class:`MemorySink` here, :class:`mlflc.results.RunWriter` for a file.
"""

from __future__ import annotations

import numpy as np

from .schema import RECORDED, SERIES, STEP_RECORDED

#: World positions computed from each stored chunk (m), in the order :func:`mlflc.model.world_points` returns them.
WORLD_POINTS = tuple(name for name, v in SERIES.items() if v.source == "sink")


class GrowingRows:
    """Rows appended a chunk at a time into arrays that double their capacity: memory grows with rows, not chunks.

    Parameters
    ----------
    widths : dict of str to int
        Each array's name and its width (0: one value per row).
    """

    def __init__(self, widths: dict):
        self._widths = widths
        self._arrays: dict = {}
        self.rows = 0

    def append(self, chunk: dict) -> None:
        """Append a chunk of rows: every name of ``widths``, rows along the first axis.

        Parameters
        ----------
        chunk : dict of str to ndarray
        """
        n = len(next(iter(chunk.values())))
        if not self._arrays or self.rows + n > len(next(iter(self._arrays.values()))):
            capacity = max(64, 2 * (self.rows + n))
            for name in self._widths:
                column = np.asarray(chunk[name])
                grown = np.empty((capacity, *column.shape[1:]), dtype=column.dtype)
                if name in self._arrays:
                    grown[: self.rows] = self._arrays[name][: self.rows]
                self._arrays[name] = grown
        for name, array in self._arrays.items():
            array[self.rows : self.rows + n] = chunk[name]
        self.rows += n

    def arrays(self) -> dict:
        """The rows so far, one array per name (zero rows of the declared width when there are none)."""
        if not self._arrays:
            return {name: np.zeros((0,) if width == 0 else (0, width)) for name, width in self._widths.items()}
        return {name: array[: self.rows].copy() for name, array in self._arrays.items()}


class MemorySink:
    """Collects the stored series and touchdown rows of a run in memory (for :func:`simulate`).

    Parameters
    ----------
    series : bool, optional
        Keep the series too; with False only the touchdown rows are kept (the kernel stores no samples).
    """

    def __init__(self, series: bool = True):
        self.records_series = series
        self._series = GrowingRows({v.name: v.width for v in (*RECORDED, *(SERIES[name] for name in WORLD_POINTS))})
        self._steps = GrowingRows({v.name: v.width for v in STEP_RECORDED})

    def append_series(self, chunk: dict) -> None:
        """Keep a segment's stored samples (``time`` and :data:`mlflc.schema.SERIES`, along the first axis).

        Parameters
        ----------
        chunk : dict of str to ndarray
        """
        self._series.append(chunk)

    def append_steps(self, rows: dict) -> None:
        """Keep a segment's touchdown rows (:data:`mlflc.schema.STEP_RECORDED`, one row per touchdown).

        Parameters
        ----------
        rows : dict of str to ndarray
        """
        self._steps.append(rows)

    def series(self) -> dict:
        """The stored samples so far, name to array (time along the first axis)."""
        return self._series.arrays()

    def steps(self) -> dict:
        """The touchdown rows so far, name to array (one row per touchdown)."""
        return self._steps.arrays()
