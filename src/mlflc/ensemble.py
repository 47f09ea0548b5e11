"""Ensembles: one experiment from several perturbed starts, run in parallel and summarized (E14).

The closed loop is chaotic at the scale of rounding, so one run is a sample. An experiment's
``ensemble: {members: N, initial_offset_std_deg: [...], initial_rate_offset_std_deg_s: [...],
seed: S}`` (or ``mlflc run --members N``) runs it N times: member 0 is the experiment as
written (its series are the ones stored), members 1 … N−1 add to its initial offsets Gaussian
perturbations of the given standard deviations, drawn from ``numpy.random.default_rng(S)``
member after member (angles, then rates). A member's sensor noise, if any, uses seed
``robot.sensors.seed + m``; its drawn terrain ``ground.terrain_seed + m`` and its random pushes
their ``seed + m``: each member meets a world of its own. Members 1 … N−1 are variants of
member 0 (:mod:`mlflc.batch.variants`): they run on the executor given (a local process pool
or a Dask cluster) while member 0 runs here, or here after it; metrics and touchdown rows only.

``ensemble.vary`` draws, for members 1 … N−1, any numeric config key from a distribution
(:class:`mlflc.config.Variation`: normal, log-normal or uniform, absolute or relative to the
nominal value), truncated to the key's valid range, from a stream of the seed of its own
(:func:`member_draws`); each member's values are stored beside its metrics.

The summary of each metric is its median, interquartile range, minimum and maximum over the
members (NaN values left out), and the fraction of members that walked the whole duration.
"""

from __future__ import annotations

import math
import pickle
from dataclasses import dataclass, field

import numpy as np

from .metrics import METRICS
from .schema import STATISTICS
from .status import RunStatus


def member_offsets(experiment) -> tuple[np.ndarray, np.ndarray]:
    """Initial angle (deg) and rate (deg/s) offsets of every member, shape (N, 3) each (E14).

    Member 0 keeps the experiment's offsets; the others add Gaussian perturbations drawn member after member
    (angles, then rates) from ``numpy.random.default_rng(ensemble.seed)``.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        Its ``simulation`` offsets and its ``ensemble`` (members, standard deviations, seed).
    """
    ensemble = experiment.ensemble
    base_angle = np.asarray(experiment.simulation.initial_offset_deg, dtype=float)
    base_rate = np.asarray(experiment.simulation.initial_rate_offset_deg_s, dtype=float)
    rng = np.random.default_rng(ensemble.seed)
    angles = np.tile(base_angle, (ensemble.members, 1))
    rates = np.tile(base_rate, (ensemble.members, 1))
    for m in range(1, ensemble.members):
        angles[m] += rng.normal(0.0, 1.0, 3) * np.asarray(ensemble.initial_offset_std_deg)
        rates[m] += rng.normal(0.0, 1.0, 3) * np.asarray(ensemble.initial_rate_offset_std_deg_s)
    return angles, rates


#: The draws of ``ensemble.vary`` come from their own stream of the ensemble's seed,
#: ``numpy.random.default_rng([seed, VARY_STREAM])``: the starts' perturbations stay as they were.
VARY_STREAM = 1
#: Draws of one member's values made at most before the ensemble is refused: a draw that
#: validation refuses (outside its key's range) is drawn again.
MAX_DRAWS = 1000


def draw(variation, nominal: float, rng: np.random.Generator) -> float:
    """One value of a key drawn by its ``ensemble.vary`` law (:class:`mlflc.config.Variation`).

    Parameters
    ----------
    variation : mlflc.config.Variation
    nominal : float
        The key's value in the experiment.
    rng : numpy.random.Generator

    Returns
    -------
    float
        Not yet truncated to the key's valid range (see :func:`member_draws`).
    """
    law = variation.law
    if law == "std":
        return nominal + variation.std * rng.standard_normal()
    if law == "relative_std":
        return nominal * (1.0 + variation.relative_std * rng.standard_normal())
    if law == "log_std":
        return nominal * math.exp(variation.log_std * rng.standard_normal())
    if law == "uniform":
        return rng.uniform(*variation.uniform)
    return nominal * (1.0 + rng.uniform(*variation.relative))


def member_draws(experiment, source: str = "ensemble") -> dict:
    """Every member's values of the ``ensemble.vary`` keys: member 0 the nominal ones.

    Members 1 … N−1 draw every key in turn (in the order written) from
    ``numpy.random.default_rng([ensemble.seed, VARY_STREAM])``; a member whose values the
    experiment's validation refuses (a mass drawn negative) draws them all again, so each
    distribution is truncated to its key's valid range and nothing invalid reaches the kernel.
    A key whose nominal value is an integer draws integers (rounded).

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        Its ``ensemble`` (members, seed, vary).
    source : str, optional
        The ensemble, for the message.

    Returns
    -------
    dict of str to ndarray, shape (N,)
        Key to every member's value, in the order of ``ensemble.vary`` (int64 for an integer
        key, else float64); empty without it.

    Raises
    ------
    mlflc.config.ConfigError
        A member whose :data:`MAX_DRAWS` draws were all refused: the last refusal's message.
    """
    from .batch.variants import apply_changes
    from .config import ConfigError, derive_experiment, numeric_value

    vary = experiment.ensemble.vary
    if not vary:
        return {}
    base_data = experiment.as_written()
    pickled = pickle.dumps(base_data)
    resolved = experiment.to_dict()
    nominal = {key: numeric_value(resolved, key) for key in vary}
    members = experiment.ensemble.members
    # An integer key's column is of integers: a member's value goes in as the file holds it.
    draws = {key: np.full(members, value) for key, value in nominal.items()}
    rng = np.random.default_rng([experiment.ensemble.seed, VARY_STREAM])
    for m in range(1, members):
        for _ in range(MAX_DRAWS):
            values = {key: draw(variation, nominal[key], rng) for key, variation in vary.items()}
            values = {key: round(v) if isinstance(nominal[key], int) else float(v) for key, v in values.items()}
            data = pickle.loads(pickled)
            try:
                apply_changes(data, values.items(), f"{source}, member {m}")
                derive_experiment(experiment, base_data, data, f"{source}, member {m}")
            except ConfigError as exc:
                refusal = exc
                continue
            for key, value in values.items():
                draws[key][m] = value
            break
        else:
            raise ConfigError(f"{refusal} (ensemble.vary: all {MAX_DRAWS} draws of this member's values were refused)")
    return draws


def member_variants(experiment, angles: np.ndarray, rates: np.ndarray, draws: dict | None = None) -> list:
    """Members 1 … N−1 as variants of the experiment: their initial offsets, sensor seeds and drawn values (E14).

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        The ensemble's experiment (member 0).
    angles, rates : ndarray, shape (N, 3)
        Every member's initial offsets, deg and deg/s (:func:`member_offsets`).
    draws : dict of str to ndarray, optional
        Every member's values of the ``ensemble.vary`` keys (:func:`member_draws`).

    Returns
    -------
    list of mlflc.batch.variants.Variant
        Member m's at index m − 1; member m's sensors use seed ``robot.sensors.seed + m``, on
        drawn terrain it walks its own, of seed ``ground.terrain_seed + m``, and its random
        pushes are those of seed ``seed + m``.
    """
    from .batch.variants import Variant

    draws = draws or {}
    own_seeds = [("ground.terrain_seed", experiment.ground.terrain_seed)] if experiment.ground.terrain_std > 0 else []
    own_seeds += [
        (f"disturbances[{i}].seed", d.seed) for i, d in enumerate(experiment.disturbances) if d.type == "random_pushes"
    ]
    return [
        Variant(
            changes=(
                ("simulation.initial_offset_deg", [float(v) for v in angles[m]]),
                ("simulation.initial_rate_offset_deg_s", [float(v) for v in rates[m]]),
                ("robot.sensors.seed", int(experiment.robot.sensors.seed + m) % (2**63)),
                *((key, int(seed + m) % (2**63)) for key, seed in own_seeds),
                *((key, values[m].item()) for key, values in draws.items()),
            ),
            label=f"member {m}",
        )
        for m in range(1, len(angles))
    ]


@dataclass
class EnsembleResult:
    """Every member's metrics and outcome.

    Attributes
    ----------
    name : str
        The experiment's name.
    initial_offset_deg, initial_rate_offset_deg_s : ndarray, shape (N, 3)
        Every member's initial offsets, deg and deg/s.
    status : ndarray of int8, shape (N,)
        :class:`~mlflc.status.RunStatus` values.
    reasons : list of str
        Why a member fell, diverged or raised ("" otherwise).
    metrics : dict of str to ndarray
        Every metric of :data:`mlflc.metrics.METRICS`, shape (N,) or (N, 3).
    steps : list of dict
        Every member's touchdown rows (as :meth:`mlflc.sinks.MemorySink.steps` gives them).
    varied : dict of str to ndarray, shape (N,)
        Every member's value of each ``ensemble.vary`` key (:func:`member_draws`).
    """

    name: str
    initial_offset_deg: np.ndarray
    initial_rate_offset_deg_s: np.ndarray
    status: np.ndarray
    reasons: list
    metrics: dict
    steps: list
    varied: dict = field(default_factory=dict)

    @property
    def members(self) -> int:
        """The number of members N."""
        return int(self.status.size)

    @property
    def walked(self) -> int:
        """How many members walked the whole duration (status ``completed``)."""
        return int(np.count_nonzero(self.status == RunStatus.COMPLETED))

    def summary(self, name: str) -> dict:
        """Median, quartiles, minimum and maximum of a metric over the members (NaN left out).

        Parameters
        ----------
        name : str
            A metric of :data:`mlflc.metrics.METRICS`.

        Returns
        -------
        dict
            Statistic of :data:`mlflc.schema.STATISTICS` to value: a float, or an ndarray (3,) per component of a
            vector metric; NaN where no member has a finite value.
        """
        values = np.asarray(self.metrics[name], dtype=float)
        return {stat: statistic(values, stat) for stat in STATISTICS}

    def as_json(self) -> dict:
        """The ensemble as JSON-ready data: members, walked (count and fraction), every metric's summary
        (NaN and infinities as null) and every member's status."""
        from .metrics import json_value

        return {
            "members": self.members,
            "walked": self.walked,
            "walked_fraction": self.walked / self.members,
            "summary": {m.name: {k: json_value(v) for k, v in self.summary(m.name).items()} for m in METRICS},
            "status": [RunStatus(int(s)).label for s in self.status],
            "varied": {key: values.tolist() for key, values in self.varied.items()},
        }


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is honest at 0 or N of N:
    16 of 16 gives 0.81–1.

    Parameters
    ----------
    successes, trials : int
        Members that walked and members run; no trials gives (0, 1).
    z : float, optional
        The standard normal quantile of the confidence level (1.96: 95 %).

    Returns
    -------
    tuple of float
        The interval's lower and upper bounds.

    Examples
    --------
    >>> [round(x, 3) for x in wilson_interval(16, 16)]
    [0.806, 1.0]
    """
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def statistic(values: np.ndarray, stat: str):
    """A statistic of :data:`mlflc.schema.STATISTICS` over rows, NaN left out (NaN where none is finite).

    Parameters
    ----------
    values : ndarray, shape (n,) or (n, 3)
        One row per member.
    stat : str
        ``median``, ``q25``, ``q75``, ``min`` or ``max``.

    Returns
    -------
    float or ndarray (3,)
        Per component for a vector.
    """
    finite = np.isfinite(values)
    if values.ndim == 1:
        kept = values[finite]
        return _reduce(kept, stat)
    return np.array([_reduce(values[finite[:, j], j], stat) for j in range(values.shape[1])])


def _reduce(values: np.ndarray, stat: str) -> float:
    if values.size == 0:
        return math.nan
    quantile = {"median": 0.5, "q25": 0.25, "q75": 0.75, "min": 0.0, "max": 1.0}[stat]
    return float(np.quantile(values, quantile))


def run_ensemble(experiment, sink=None, progress=None, executor=None):
    """Run an experiment's ensemble: member 0 here (into ``sink``), the others on an executor.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        An experiment with an ``ensemble`` section (E14).
    sink, progress
        For member 0, as :func:`mlflc.simulation.run_kernel` takes them.
    executor : optional
        From :func:`mlflc.batch.make_executor` (a process pool or a Dask cluster); without
        one, the other members run here too, one after the other.

    Returns
    -------
    raw, values : dict
        Member 0's :func:`mlflc.simulation.run_experiment` outcome.
    ensemble : EnsembleResult
    """
    from . import simulation
    from .batch.variants import VariantRunner, gather

    source = f"ensemble of {experiment.name}"
    angles, rates = member_offsets(experiment)
    draws = member_draws(experiment, source)
    others = member_variants(experiment, angles, rates, draws)
    runner = VariantRunner(experiment, executor, steps=True, source=source)
    tasks = [(m + 1, variant) for m, variant in enumerate(others)]
    runner.submit(tasks)
    # With an executor the other members run while member 0 runs here; without one, after it.
    tee = StepsTee(sink)
    raw, values = simulation.run_experiment(experiment, tee, progress)
    first = {
        "rows": np.array([0]),
        "status": np.array([RunStatus.from_label(raw["status"])], dtype=np.int8),
        "message": [raw["reason"]],
        "columns": {m.name: np.array([values[m.name]]) for m in METRICS},
        "steps": [tee.kept.steps()],
    }
    out = gather([first, *runner.results()], len(tasks) + 1)
    columns = {m.name: out["columns"][m.name] for m in METRICS}
    return (
        raw,
        values,
        EnsembleResult(experiment.name, angles, rates, out["status"], out["message"], columns, out["steps"], draws),
    )


class StepsTee:
    """A sink that passes everything on to ``sink`` (if any) and keeps the touchdown rows.

    Parameters
    ----------
    sink : object, optional
        A sink of :func:`mlflc.simulation.run_kernel`; its ``records_series`` is this one's.
    """

    def __init__(self, sink=None):
        from .sinks import MemorySink

        self._sink = sink
        self.kept = MemorySink(series=False)
        self.records_series = sink is not None and sink.records_series

    def append_series(self, chunk: dict) -> None:
        """Pass a segment's stored samples on (the kernel stores some only when ``sink`` records series).

        Parameters
        ----------
        chunk : dict of str to ndarray
        """
        self._sink.append_series(chunk)

    def append_steps(self, rows: dict) -> None:
        """Keep a segment's touchdown rows and pass them on.

        Parameters
        ----------
        rows : dict of str to ndarray
        """
        self.kept.append_steps(rows)
        if self._sink is not None:
            self._sink.append_steps(rows)


def run_simulation_into(out_root, experiment, argv, started, progress=None, compression=None, executor=None):
    """Simulate ``experiment`` (and its ensemble's other members) straight into a new run directory.

    The series of the run stored (member 0) are written as it goes (:func:`mlflc.results.write_run`).

    Parameters
    ----------
    out_root : Path
        The folder of run directories.
    experiment : mlflc.config.Experiment
        The resolved experiment.
    argv : sequence of str
        The command line, recorded in ``meta.json``.
    started : datetime
        When the run started (UTC): the directory's name and ``created_utc``.
    progress : callable, optional
        As :func:`mlflc.simulation.run_kernel` takes it.
    compression : int, optional
        Deflate level of the series (default :data:`mlflc.results.SERIES_COMPRESSION`).
    executor : optional
        Runs the ensemble's other members (:func:`run_ensemble`).

    Returns
    -------
    run_dir : Path
    raw, metrics : dict
        :func:`mlflc.simulation.run_kernel`'s outcome (``status``, ``reason``, ...) and the metrics of the run
        whose series are stored (member 0 of an ensemble).
    ensemble : EnsembleResult
        Every member's metrics (one member for a single run).

    Raises
    ------
    mlflc.storage.StorageError
        A failed write (a full disk); nothing is kept.
    """
    from .results import SERIES_COMPRESSION, write_run
    from .simulation import design_record

    def simulate_members(writer):
        raw, values, ensemble = run_ensemble(experiment, writer, progress, executor=executor)
        return raw, values, ensemble, design_record(experiment)

    level = SERIES_COMPRESSION if compression is None else compression
    run_dir, (raw, values, ensemble, _) = write_run(out_root, experiment, argv, started, simulate_members, level)
    return run_dir, raw, values, ensemble
