"""Reading a run file into memory for plotting.

:func:`load_run` reads every series of a ``result.h5`` (layout in :mod:`mlflc.results`)
and its resolved experiment, so that the figure functions never touch HDF5 and a damaged
file fails once, here, with a :class:`mlflc.results.ResultFileError` the user can read.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..results import SERIES, STEPS, ResultFileError, open_result, read_metrics, result_path
from ..sweep import KIND as SWEEP_KIND


@dataclass(frozen=True)
class RunData:
    """One run, as stored in its ``result.h5``.

    Attributes
    ----------
    source : Path
        The ``result.h5`` read.
    status : str
        ``completed``, ``fell`` or ``diverged``.
    experiment : mlflc.config.Experiment
        The resolved experiment (root attribute ``config_yaml``).
    config_yaml : str
        Its YAML text, as stored.
    series : dict of str to ndarray
        ``time`` (n,) s and every series of :data:`mlflc.results.SERIES`: ``q``,
        ``q_ref`` (n, 3) rad in the current support frame, ``qd``, ``qd_ref`` rad/s,
        ``torque`` N·m, ``surface`` 1, ``stance_foot``, ``hip``, ``torso_com``,
        ``swing_foot`` (n, 2) m in the world frame.
    steps : dict of str to ndarray
        One row per touchdown: ``time`` s, ``duration`` s, ``length`` m, ``stance_angle``
        rad, ``hip_height`` m.
    design : dict of str to ndarray
        ``poles_re``, ``poles_im`` (NaN when the run gave scaling factors), ``char_poly``,
        ``scaling_factors`` (3, 6), ``gains`` (3,) N·m.
    metrics : dict
        Metric name to value, as in :mod:`mlflc.metrics`.
    """

    source: Path
    status: str
    experiment: object
    config_yaml: str
    series: dict
    steps: dict
    design: dict
    metrics: dict

    @property
    def run_dir(self) -> Path:
        return self.source.parent

    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def label(self) -> str:
        """Short name for legends: the run directory's name (unique per run)."""
        return self.run_dir.name

    @property
    def time(self) -> np.ndarray:
        return self.series["time"]

    @property
    def poles(self) -> np.ndarray | None:
        """The five switching-surface poles (complex), or None for explicit scaling factors."""
        poles = self.design["poles_re"] + 1j * self.design["poles_im"]
        return None if np.isnan(poles).any() else poles

    @property
    def schedule(self) -> list[tuple[float, float, float, float]]:
        """Gait-speed segments as (start s, end s, θm deg, T_m s), the last ending at the run's end."""
        segments = self.experiment.gait.schedule
        end_time = float(self.time[-1]) if self.time.size else 0.0
        out = []
        for k, seg in enumerate(segments):
            stop = segments[k + 1].start if k + 1 < len(segments) else max(end_time, seg.start)
            if seg.start <= end_time:
                out.append((seg.start, min(stop, end_time), seg.theta_m_deg, seg.T_m))
        return out


def is_sweep_file(path) -> bool:
    """Whether ``path`` is an HDF5 file whose root attribute ``kind`` is ``mlflc-sweep``."""
    import h5py

    path = Path(path)
    if not path.is_file():
        return False
    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("kind")
    except OSError:
        return False
    if isinstance(kind, bytes):
        kind = kind.decode()
    return kind == SWEEP_KIND


def load_run(path) -> RunData:
    """Read a run directory or ``result.h5`` completely.

    Parameters
    ----------
    path : str or Path
        A run directory or its ``result.h5``.

    Returns
    -------
    RunData

    Raises
    ------
    mlflc.results.ResultFileError
        Missing, partial, damaged or not a run file; the message names the file.
    """
    import yaml

    from ..config import ConfigError, experiment_from_data

    file = result_path(path)
    f = open_result(path)
    try:
        with f:
            status = str(f.attrs["status"])
            config_yaml = str(f.attrs["config_yaml"])
            series = {"time": np.asarray(f["time"][()], dtype=float)}
            for name in SERIES:
                series[name] = np.asarray(f[name][()], dtype=float)
            steps = {name: np.asarray(f["steps"][name][()], dtype=float) for name in STEPS if name in f["steps"]}
            design = {
                name: np.asarray(f["design"][name][()])
                for name in ("poles_re", "poles_im", "char_poly", "scaling_factors", "gains")
            }
            metrics = read_metrics(f["metrics"])
    except (KeyError, OSError, ValueError) as exc:
        # A file cut short can open yet fail on reading a dataset.
        raise ResultFileError(f"{file}: damaged or incomplete run file ({exc})") from None
    n = series["time"].shape[0]
    bad = [name for name, a in series.items() if a.shape[0] != n or (a.ndim > 1 and a.shape[1] not in (2, 3))]
    if bad:
        raise ResultFileError(f"{file}: damaged run file (series of unequal length: {', '.join(bad)})")
    try:
        experiment = experiment_from_data(yaml.safe_load(config_yaml), str(file), file.parent.name)
    except (ConfigError, yaml.YAMLError) as exc:
        raise ResultFileError(f"{file}: its stored experiment cannot be read ({exc})") from None
    return RunData(
        source=file,
        status=status,
        experiment=experiment,
        config_yaml=config_yaml,
        series=series,
        steps=steps,
        design=design,
        metrics=metrics,
    )
