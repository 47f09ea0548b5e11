"""Variants of one experiment, run as a batch: ensemble members, sweep designs, stability probes.

A :class:`Variant` is the base experiment with some values changed (dotted keys, as the command
line's ``KEY=VALUE``), perhaps started from another state or stopped after a number of support
exchanges. :class:`VariantRunner` sends batches of them to an executor of
:mod:`mlflc.batch.executors` (a local pool of processes, or a Dask cluster) or runs them here,
and hands back each batch's results as it finishes; :func:`run_variants` runs a list of
variants to the end.

The base experiment goes to each worker once (``executor.prepare``), as written (its file
with the overrides applied, :meth:`mlflc.config.Experiment.as_written`), and is validated
there once. A variant's changes are made to that data, so the defaults that follow from a
changed value (a torso's inertia from its mass, E2) follow it, as in the file with that value
written. A variant is derived from it by validating only the sections its changes touch
(:func:`mlflc.config.derive_experiment`), and a variant with no changes runs on the base's own
kernel inputs. Each variant runs without stored series; its result is its status, why it fell
(if it did), its metrics, its RK4 steps, its end time, its poles and, where asked for, its
touchdown rows.

A batch whose local worker died is sent again (twice at most, the pool restarted once per
loss); after that, or when Dask gave up on it, its variants are recorded as errors that say so.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import pickle
import warnings
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np

from ..metrics import METRICS
from ..status import RunStatus

#: How often a batch is sent again after its local worker process died.
MAX_RETRIES = 2
#: A walk asked to stop after n exchanges may take (n + 1)·this·T_m seconds (T_m of the first
#: gait segment); one that has not made them by then has stalled (stands, or shuffles).
STEP_TIME_BUDGET = 3.0
#: Base experiments kept per worker process (by hash): a worker may serve several batches at once.
_BASES_KEPT = 8
_BASES: dict = {}


@dataclasses.dataclass(frozen=True)
class Variant:
    """One run of a batch: the base experiment with ``changes``.

    Attributes
    ----------
    changes : tuple of (str, object)
        Dotted keys and their values, applied in order (``("controller.gains", [400, 300, 400])``,
        ``("disturbances", [...])``); a :class:`VariantRunner` may be given its own way to apply
        them (a sweep's pole axes).
    start : tuple of float, optional
        The state at t = 0, (θ1, θ2, θ3, θ̇1, θ̇2, θ̇3) rad and rad/s, instead of the experiment's.
    exchanges : int, optional
        Stop just after this many support exchanges (see :data:`STEP_TIME_BUDGET`); the
        experiment's duration is then not used.
    label : str, optional
        Names the variant in messages ("row 3 (design-3)", "member 5"); default its row.
    """

    changes: tuple = ()
    start: tuple | None = None
    exchanges: int | None = None
    label: str = ""


def apply_changes(data: dict, changes, where: str) -> None:
    """Set each ``(key, value)`` of ``changes`` in raw experiment data (keys read by :func:`mlflc.config.parse_key`).

    Parameters
    ----------
    data : dict
        Raw experiment data, changed in place.
    changes : sequence of (str, object)
        Dotted keys and their values.
    where : str
        The variant, for the messages.

    Raises
    ------
    mlflc.config.ConfigError
        A key that cannot be set.
    """
    from ..config import ConfigError, parse_key, set_path

    for key, value in changes:
        try:
            set_path(data, parse_key(key), value, key)
        except ValueError as exc:
            raise ConfigError(f"{where}: {exc}") from None


def experiment_with(experiment, changes, source: str):
    """The experiment with ``changes`` set in its data as written, validated as a file is.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
    changes : sequence of (str, object)
        Dotted keys and their values.
    source : str
        What the new experiment is, for the messages.

    Raises
    ------
    mlflc.config.ConfigError
        A key that cannot be set, or data that validation refuses.
    """
    from ..config import experiment_from_data

    data = experiment.as_written()
    apply_changes(data, changes, source)
    return experiment_from_data(data, source, experiment.name)


def result_columns(n: int) -> dict:
    """NaN result columns of ``n`` variants: every metric, ``t_end`` and the poles NaN, ``rk4_steps`` zero.

    Parameters
    ----------
    n : int
        Number of variants.

    Returns
    -------
    dict of str to ndarray
        Every metric of :data:`mlflc.metrics.METRICS` ((n,) or (n, 3)), ``t_end`` (n,) s,
        ``rk4_steps`` (n,), ``poles_re`` and ``poles_im`` (n, 5).
    """
    columns = {m.name: np.full((n, 3) if m.is_vector else n, np.nan) for m in METRICS}
    columns.update(
        t_end=np.full(n, np.nan),
        rk4_steps=np.zeros(n, dtype=np.int64),
        poles_re=np.full((n, 5), np.nan),
        poles_im=np.full((n, 5), np.nan),
    )
    return columns


def lost_result(tasks, message: str) -> dict:
    """A batch's result when its worker was lost: every variant an error with ``message``.

    Parameters
    ----------
    tasks : sequence of (int, Variant)
        The batch.
    message : str
        Why its variants have no result.

    Returns
    -------
    dict
        As :func:`run_batch` returns it, every status :attr:`mlflc.status.RunStatus.ERROR`.
    """
    n = len(tasks)
    return {
        "rows": np.array([row for row, _ in tasks], dtype=np.int64),
        "status": np.full(n, RunStatus.ERROR, dtype=np.int8),
        "message": [message] * n,
        "columns": result_columns(n),
        "steps": [{} for _ in range(n)],
    }


def _base(work: dict):
    """This worker's validated base experiment, its data (pickled) and kernel inputs."""
    from .. import simulation
    from ..config import experiment_from_data

    key = work["key"]
    if key not in _BASES:
        if len(_BASES) >= _BASES_KEPT:
            _BASES.clear()
        base_data = pickle.loads(work["experiment"])
        experiment = experiment_from_data(pickle.loads(work["experiment"]), work["source"], base_data["name"])
        _BASES[key] = (experiment, base_data, work["experiment"], simulation.kernel_inputs(experiment))
    return _BASES[key]


def run_batch(work: dict, tasks: list) -> dict:
    """Run a batch of variants without stored series (what an executor runs in a worker).

    Parameters
    ----------
    work : dict
        What :class:`VariantRunner` sends every worker once: the base experiment as written
        (pickled), its hash, what the variants are (for messages), how their changes are applied, and whether
        touchdown rows and metrics are wanted.
    tasks : list of (int, Variant)
        The variants and their rows (the caller's numbering).

    Returns
    -------
    dict
        ``rows`` (int64), ``status`` (int8 :class:`~mlflc.status.RunStatus` values: ``invalid``
        for changes that validation refuses, ``error`` for a run that raised), ``message`` (why,
        or "") and ``columns`` (:func:`result_columns`), in the order of ``tasks``; ``steps``: each
        variant's touchdown rows (``{}`` unless asked for).
    """
    from .. import metrics, simulation, sinks
    from ..config import ConfigError, derive_experiment

    base, base_data, pickled, base_inputs = _base(work)
    apply: Callable = work["apply"] or apply_changes
    n = len(tasks)
    columns = result_columns(n)
    status = np.full(n, RunStatus.ERROR, dtype=np.int8)
    messages = [""] * n
    steps: list[dict] = [{} for _ in range(n)]
    # Three passes over the batch (derive, run, measure) rather than one per variant: each
    # pass's Python stays in the processor's caches, which a kernel run in between would evict.
    prepared = []
    for i, (row, variant) in enumerate(tasks):
        where = variant.label or f"{work['source']}, row {row}"
        experiment = base
        if variant.changes:
            data = pickle.loads(pickled)
            try:
                apply(data, variant.changes, where)
                experiment = derive_experiment(base, base_data, data, where)
            except ConfigError as exc:
                status[i], messages[i] = RunStatus.INVALID, str(exc)
                continue
        if experiment.controller.poles is not None:
            poles = np.array(experiment.controller.poles, dtype=complex)
            columns["poles_re"][i], columns["poles_im"][i] = poles.real, poles.imag
        try:
            inputs = base_inputs if experiment is base else simulation.kernel_inputs(experiment, (base, base_inputs))
        except Exception as exc:  # a variant that raises is a result of the batch, not its end
            status[i], messages[i] = RunStatus.ERROR, f"{type(exc).__name__}: {exc}"
            continue
        prepared.append((i, experiment, _started(inputs, variant)))
    finished = []
    # Falling and diverging variants overflow by nature; their status says so, warnings would
    # only scroll over a progress bar.
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for i, experiment, inputs in prepared:
            sink = sinks.MemorySink(series=False) if work["steps"] else None
            try:
                raw = simulation.run_kernel(inputs, sink)
            except Exception as exc:
                status[i], messages[i] = RunStatus.ERROR, f"{type(exc).__name__}: {exc}"
                continue
            if sink is not None:
                steps[i] = sink.steps()
            columns["rk4_steps"][i] = raw["n_integrated"]
            columns["t_end"][i] = raw["t_end"]
            status[i] = RunStatus.from_label(raw["status"])
            messages[i] = raw["reason"]
            finished.append((i, experiment, inputs, raw))
        if work["metrics"] and finished:
            rows, experiments, inputs_of, raws = (list(c) for c in zip(*finished))
            try:
                values = metrics.compute_columns(
                    raws, experiments, [inputs.gains for inputs in inputs_of], [inputs.plant for inputs in inputs_of]
                )
            except Exception as exc:
                for i in rows:
                    status[i], messages[i] = RunStatus.ERROR, f"{type(exc).__name__}: {exc}"
            else:
                for metric in METRICS:
                    columns[metric.name][rows] = values[metric.name]
    return {
        "rows": np.array([row for row, _ in tasks], dtype=np.int64),
        "status": status,
        "message": messages,
        "columns": columns,
        "steps": steps,
    }


def _started(inputs, variant: Variant):
    """``inputs`` from the variant's own start, stopping after its exchanges (when it has them)."""
    if variant.start is None and variant.exchanges is None:
        return inputs
    options = inputs.options
    if variant.exchanges is not None:
        budget = (variant.exchanges + 1) * STEP_TIME_BUDGET * float(inputs.schedule[0, 2])
        # A walk on a list of heights stops at the last of them even so.
        stop = min(int(variant.exchanges), inputs.heights.size) if inputs.heights.size else int(variant.exchanges)
        options = options._replace(stop_after_touchdowns=stop, n_total=math.ceil(budget / options.dt))
    y0 = inputs.y0 if variant.start is None else np.asarray(variant.start, dtype=float)
    return dataclasses.replace(inputs, y0=y0, options=options)


class VariantRunner:
    """Variants of one experiment, in batches, on an executor or in this process.

    Parameters
    ----------
    base : mlflc.config.Experiment
        The experiment the variants change.
    executor : optional
        From :func:`mlflc.batch.make_executor`; None runs every batch here, as results are asked for.
    steps : bool, optional
        Return every variant's touchdown rows too.
    metrics : bool, optional
        Compute every variant's metrics (stability probes need only their touchdowns).
    apply : callable, optional
        ``apply(data, changes, where)`` sets a variant's changes in the base's raw data (default
        :func:`apply_changes`); a module-level function, since it travels to the workers.
    source : str, optional
        What the variants are, for the messages ("sweep s.yaml", "ensemble of fig09").

    Notes
    -----
    :meth:`submit` queues tasks, :meth:`submit_batches` batches cut by the caller (an iterable,
    read as slots free up: a sweep's rows need not all be made into variants first); both start
    the first batches on the executor at once;
    :meth:`results` runs the rest and yields each batch's result as it finishes, keeping
    ``executor.slots`` batches in flight.
    """

    def __init__(self, base, executor=None, *, steps=False, metrics=True, apply=None, source="variants"):
        # The experiment as written: a variant's changes are made where the file would make them.
        written = pickle.dumps(base.as_written())
        self.work: dict[str, Any] = {
            "experiment": written,
            "key": hashlib.sha256(written).hexdigest(),
            "source": source,
            "apply": apply,
            "steps": steps,
            "metrics": metrics,
        }
        self.executor = executor
        self._queued: deque = deque()
        self._in_flight: dict = {}
        self._losses: dict = {}
        # What the executor sends its workers for this base (several runners may share one executor).
        self._prepared = executor.prepare(self.work) if executor is not None else None

    def submit(self, tasks: list) -> None:
        """Queue ``(row, Variant)`` tasks, cut into about four batches per worker (:func:`batch_size`).

        Parameters
        ----------
        tasks : list of (int, Variant)
            The variants and their rows.
        """
        size = batch_size(len(tasks), self.executor.workers if self.executor is not None else 1)
        self.submit_batches(tasks[k : k + size] for k in range(0, len(tasks), size))

    def submit_batches(self, batches: Iterable[list]) -> None:
        """Queue batches of ``(row, Variant)`` tasks; with an executor, start as many as it has slots for now.

        Parameters
        ----------
        batches : iterable of list of (int, Variant)
            Read lazily, one batch at a time.
        """
        self._queued.append(iter(batches))
        if self.executor is not None:
            self._fill()

    def _next_batch(self):
        while self._queued:
            batch = next(self._queued[0], None)
            if batch is not None:
                return list(batch)
            self._queued.popleft()
        return None

    def _fill(self, slots: int | None = None) -> None:
        """Keep ``slots`` (default ``executor.slots``) batches in flight while any are queued."""
        executor = self.executor
        slots = executor.slots if slots is None else slots
        while len(self._in_flight) < slots and (batch := self._next_batch()) is not None:
            self._in_flight[executor.submit(run_batch, self._prepared, batch)] = (batch, executor.generation)

    def results(self, wait_seconds: float = 0.2) -> Iterator[dict]:
        """Run the queued batches; yield each one's result (:func:`run_batch`) as it finishes.

        Parameters
        ----------
        wait_seconds : float, optional
            How long to wait for a batch before looking again (a stop signal acts between looks).

        Yields
        ------
        dict
            One batch's result; a batch lost with its workers gives :func:`lost_result`.
        """
        for _, result in results_of([self], wait_seconds):
            yield result

    def finished(self) -> Iterator[dict]:
        """The results of the batches in flight that have finished already, without waiting or starting others.

        What a caller that stops early (a sweep's ``--fail-fast``) still takes: those batches ran, and
        are not to be run again. A batch lost with its worker is not sent again.

        Yields
        ------
        dict
            One batch's result (:func:`run_batch`).
        """
        if self.executor is None or not self._in_flight:
            return
        for future in self.executor.wait(list(self._in_flight), timeout=0):
            result = self._outcome(future, retry=False)
            if result is not None:
                yield result

    def _outcome(self, future, retry: bool) -> dict | None:
        """A finished batch's result; None when it was sent again (its worker was lost)."""
        executor = self.executor
        batch, generation = self._in_flight.pop(future)
        try:
            return future.result()
        except Exception as exc:
            action = executor.lost(exc)
            if action is None:
                raise
            key = batch[0][0]
            self._losses[key] = self._losses.get(key, 0) + 1
            if not retry:
                return None
            if action == "retry" and self._losses[key] <= MAX_RETRIES:
                if generation == executor.generation:  # the first loss of this pool restarts it
                    executor.recover()
                self._in_flight[executor.submit(run_batch, self._prepared, batch)] = (batch, executor.generation)
                return None
            return lost_result(
                batch,
                f"the worker running this variant was lost {self._losses[key]} time(s) "
                f"({type(exc).__name__}): killed, or out of memory?",
            )


def results_of(runners, wait_seconds: float = 0.2) -> Iterator[tuple[int, dict]]:
    """Run the queued batches of several runners that share one executor; yield each result as it finishes.

    The runners keep ``executor.slots`` batches in flight between them, taken from their queues
    in turn; batches queued while this runs (between two results) are run too.

    Parameters
    ----------
    runners : sequence of VariantRunner
        Runners of one executor (or all of none: then every batch runs here, runner by runner).
    wait_seconds : float, optional
        How long to wait for a batch before looking again (a stop signal acts between looks).

    Yields
    ------
    tuple of (int, dict)
        The runner's index in ``runners`` and one batch's result (:func:`run_batch`); a batch
        lost with its workers gives :func:`lost_result`.
    """
    from ..storage import raise_if_stopped

    executor = runners[0].executor if runners else None
    if executor is None:
        while True:
            pending = [(i, batch) for i, r in enumerate(runners) if (batch := r._next_batch()) is not None]
            if not pending:
                return
            for i, batch in pending:
                yield i, run_batch(runners[i].work, batch)
    while True:
        raise_if_stopped()  # a Ctrl-C that Python lost acts here
        for runner in runners:
            others = sum(len(r._in_flight) for r in runners if r is not runner)
            runner._fill(executor.slots - others)
        owner = {future: i for i, r in enumerate(runners) for future in r._in_flight}
        if not owner:
            return
        for future in executor.wait(list(owner), timeout=wait_seconds):
            result = runners[owner[future]]._outcome(future, retry=True)
            if result is not None:
                yield owner[future], result


def batch_size(n: int, workers: int, per_worker: int = 4, at_most: int | None = None) -> int:
    """Variants per batch: about ``per_worker`` batches for each worker, at most ``at_most`` variants each.

    Parameters
    ----------
    n : int
        Variants to run.
    workers : int
        The executor's workers.
    per_worker : int, optional
        Batches per worker: more balance the load better, fewer cost less in messages.
    at_most : int, optional
        Variants per batch at most.

    Returns
    -------
    int
        At least 1.
    """
    size = max(1, math.ceil(n / (per_worker * max(1, workers))))
    return size if at_most is None else min(size, at_most)


def run_variants(base, variants, executor=None, **options) -> dict:
    """Run variants of ``base`` to the end and gather their results in order.

    Parameters
    ----------
    base : mlflc.config.Experiment
        The experiment the variants change.
    variants : sequence of Variant
        The variants; row i of the result is ``variants[i]``.
    executor : optional
        From :func:`mlflc.batch.make_executor`; None runs them here.
    **options
        ``steps``, ``metrics``, ``apply`` and ``source``, as :class:`VariantRunner` takes them.

    Returns
    -------
    dict
        ``status``, ``message``, ``columns`` and ``steps`` as :func:`run_batch` gives them, one
        row per variant.

    Examples
    --------
    >>> from mlflc.config import Experiment
    >>> base = Experiment(name="walk", simulation={"duration": 0.05})
    >>> out = run_variants(base, [Variant(), Variant((("controller.gains", [0, 0, 0]),))])
    >>> [RunStatus(int(s)).label for s in out["status"]]
    ['completed', 'completed']
    """
    runner = VariantRunner(base, executor, **options)
    tasks = list(enumerate(variants))
    runner.submit(tasks)
    return gather(runner.results(), len(tasks))


def gather(results: Iterable[dict], n: int) -> dict:
    """Batches' results (:meth:`VariantRunner.results`) put together in row order.

    Parameters
    ----------
    results : iterable of dict
        Results of batches whose rows are 0 … n − 1 between them.
    n : int
        Rows in all.

    Returns
    -------
    dict
        ``status``, ``message``, ``columns`` and ``steps``, one row per variant; a row no batch
        gave stays an error with no message.
    """
    columns = result_columns(n)
    status = np.full(n, RunStatus.ERROR, dtype=np.int8)
    messages = [""] * n
    steps: list[dict] = [{} for _ in range(n)]
    for part in results:
        rows = part["rows"]
        status[rows] = part["status"]
        for k, row in enumerate(rows):
            messages[row] = part["message"][k]
            steps[row] = part["steps"][k]
        for name, values in part["columns"].items():
            columns[name][rows] = values
    return {"status": status, "message": messages, "columns": columns, "steps": steps}
