"""One run of an experiment, made in this process or read from its ``result.h5``: the run object.

:func:`mlflc.simulate` returns a :class:`Run`; :meth:`Run.load` reads a run directory (or its
``result.h5``) into the same type, and :meth:`Run.save` writes a run into a new run directory as
``mlflc run`` does. The figures of :mod:`mlflc.plots` take a Run, so a run made in Python is drawn
without being written first. Its variables are those of :mod:`mlflc.schema`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .results import ResultFileError, open_result, result_path, write_run
from .runfile import GAIN_TERMS, checked, read_header, read_series
from .schema import STABILITY
from .status import RunStatus

if TYPE_CHECKING:
    from .config import Experiment

#: A diverged run is drawn up to its last sample whose every stored value is finite and within
#: this magnitude: past it the state is on its way to overflow, and neither an axis nor what the
#: figures derive from it (energies, positions) can be drawn.
DRAWABLE_LIMIT = 1e6


@dataclass(frozen=True, eq=False)
class Run:
    """One run: its series, touchdowns, design, metrics and Lemma 3 along it.

    Each stored series is also an attribute: ``run.time``, ``run.q``, ``run.torque``, …

    Attributes
    ----------
    status : str
        ``completed``, ``fell`` or ``diverged``.
    experiment : mlflc.config.Experiment
        The resolved experiment.
    series : dict of str to ndarray
        ``time`` (n,) s and every series of :data:`mlflc.schema.SERIES`: ``q``, ``q_ref`` (n, 3)
        rad in the current support frame, ``qd``, ``qd_ref`` rad/s, ``torque`` N·m (applied),
        ``surface`` 1, ``stance_foot``, ``hip``, ``torso_com``, ``swing_foot`` (n, 2) m in the
        world frame.
    steps : dict of str to ndarray
        One row per touchdown (:data:`mlflc.schema.STEPS`).
    design : dict of str to ndarray
        ``poles_re``, ``poles_im`` (NaN when the run gave scaling factors), ``char_poly``,
        ``scaling_factors`` (3, 6), ``gains`` (3,) N·m.
    metrics : dict
        Metric name to value (:mod:`mlflc.metrics`).
    stability : dict of str to ndarray
        Lemma 3 at the stored samples (:data:`mlflc.schema.STABILITY`, E18); empty for files
        written before the ``/stability`` group existed.
    source : Path or None
        The ``result.h5`` the run was read from or saved to; None for a run only in memory.
    kernel_build : dict or None
        Which build of the kernel ran it (:func:`mlflc.aot.build_of`), where known.
    """

    status: str
    experiment: Experiment
    series: dict
    steps: dict
    design: dict
    metrics: dict
    stability: dict = field(default_factory=dict)
    source: Path | None = None
    kernel_build: dict | None = None

    def __getattr__(self, name: str) -> np.ndarray:
        # Only for names that are not fields: a stored series by its name.
        series = self.__dict__.get("series")
        if series is None or name.startswith("__") or name not in series:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute or series {name!r}")
        return series[name]

    @property
    def run_dir(self) -> Path | None:
        """The run directory it was read from or saved to (None for a run only in memory)."""
        return None if self.source is None else self.source.parent

    @property
    def name(self) -> str:
        """The experiment's name."""
        return self.experiment.name

    @property
    def label(self) -> str:
        """Short name for legends: the run directory's name (unique per run; a ``latest-`` link's
        target's), or the experiment's name for a run only in memory."""
        return self.name if self.run_dir is None else self.run_dir.resolve().name

    @property
    def poles(self) -> np.ndarray | None:
        """The five switching-surface poles (complex), or None for explicit scaling factors."""
        poles = self.design["poles_re"] + 1j * self.design["poles_im"]
        return None if np.isnan(poles).any() else poles

    @property
    def schedule(self) -> list[tuple[float, float, float, float]]:
        """Gait-speed segments as (start s, end s, θm deg, T_m s), the last ending at the run's end."""
        segments = self.experiment.gait.schedule
        time = self.series["time"]
        end_time = float(time[-1]) if time.size else 0.0
        out = []
        for k, seg in enumerate(segments):
            stop = segments[k + 1].start if k + 1 < len(segments) else max(end_time, seg.start)
            if seg.start <= end_time:
                out.append((seg.start, min(stop, end_time), seg.theta_m_deg, seg.T_m))
        return out

    @classmethod
    def load(cls, path, required_metrics: tuple[str, ...] = ()) -> Run:
        """Read a run directory or its ``result.h5`` completely.

        Parameters
        ----------
        path : str or Path
            A run directory or its ``result.h5``.
        required_metrics : tuple of str, optional
            Metrics the file must hold (an older mlflc may not have written some).

        Returns
        -------
        Run

        Raises
        ------
        mlflc.results.ResultFileError
            Missing, partial, damaged or not a run file (every dataset is checked against the
            layout first, :mod:`mlflc.runfile`); the message names the file and the dataset.
        """
        file = result_path(path)
        try:
            with open_result(path) as f:
                stored = checked(f, file)
                header = read_header(stored)
                missing = [name for name in required_metrics if name not in header.metrics]
                if missing:
                    stored.fail(f"no /metrics/{missing[0]}")
                series, steps, design, stability = read_series(stored, header.status)
        except (OSError, RuntimeError) as exc:  # HDF5 cannot read a damaged block
            raise ResultFileError(f"{file}: damaged or incomplete run file ({exc})") from None
        return cls(header.status, header.experiment, series, steps, design, header.metrics, stability, file)

    def save(self, out_root, argv=("mlflc.Run.save",)) -> Path:
        """Write the run into a new run directory under ``out_root``, as ``mlflc run`` does.

        Parameters
        ----------
        out_root : str or Path
            Folder of run directories (made if missing).
        argv : sequence of str, optional
            What made the run, for its ``meta.json``.

        Returns
        -------
        Path
            The new run directory (``result.h5``, ``config.yaml``, ``meta.json``).

        Raises
        ------
        ValueError
            For a run without its series (``simulate(..., record=False)``) or without Lemma 3's (a
            file an older mlflc wrote): a run file holds both.
        """
        from .storage import utc_now

        if self.series["time"].size == 0 or set(self.stability) != set(STABILITY):
            raise ValueError(f"{self.name}: only a run with all its stored series can be saved")

        def replay(writer):
            writer.append_series({**self.series, **self.stability})
            writer.append_steps(self.steps)
            raw = {"status": self.status, "kernel_build": self.kernel_build or {}}
            return raw, self.metrics, None, self.design

        run_dir, _ = write_run(Path(out_root), self.experiment, argv, utc_now(), replay)
        return run_dir

    def drawable(self) -> Run:
        """The run as far as it can be drawn: a diverged run up to :func:`drawable_rows`, others as they are.

        Returns
        -------
        Run
        """
        if self.status != RunStatus.DIVERGED.label:
            return self
        rows = drawable_rows(self.series, self.stability)
        return replace(
            self,
            series={name: values[:rows] for name, values in self.series.items()},
            stability={name: values[:rows] for name, values in self.stability.items()},
        )


def drawable_rows(series: dict, stability: dict) -> int:
    """How many leading samples of a run can be drawn: all values finite and within :data:`DRAWABLE_LIMIT`.

    Parameters
    ----------
    series : dict of str to ndarray
        A run's stored series, samples along the first axis.
    stability : dict of str to ndarray
        Its Lemma 3 series. The gain terms are left out: an unbounded needed gain is a value of
        its own, drawn as such.

    Returns
    -------
    int
        At least 1 (the start).

    Examples
    --------
    >>> drawable_rows({"q": np.array([[0.1], [2e7], [0.2]])}, {})
    1
    """
    arrays = [*series.values(), *(v for name, v in stability.items() if name not in GAIN_TERMS)]
    rows = min(len(values) for values in arrays)
    for values in arrays:
        flat = np.asarray(values, dtype=float).reshape(len(values), -1)[:rows]
        bad = ~(np.abs(flat) <= DRAWABLE_LIMIT).all(axis=1)
        if bad.any():
            rows = int(np.argmax(bad))
    return max(rows, 1)
