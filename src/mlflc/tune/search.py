"""The search: an Optuna study, resumed to its total, whose trials walk on the variants engine.

* **Storage.** The study lives in a SQLite file in the output folder by default, or at
  ``--storage``: a database URL (``postgresql://…``, ``mysql://…``, ``sqlite:///…``) or
  ``journal:PATH``, Optuna's journal file. Several processes, on several machines, cooperate on
  one study: each asks for trials while the study has fewer than the total finished or running.
* **Resume.** The study stores the spec's fingerprint (:attr:`mlflc.tune.spec.TuneSpec.fingerprint`);
  a spec that differs is refused with what differs. A running trial records its process: one
  whose process is gone (seen from its host), or whose heartbeat stopped (a database storage,
  seen from any host), is marked failed and its parameters are queued again, so they are
  evaluated first. A stop signal fails the trials in flight and queues them again the same way.
  A journal file has no heartbeat: there another host's killed trials stay running until a later
  process finds them older than :data:`JOURNAL_STALE_SECONDS`.
* **Samplers.** TPE with constraints for one objective, NSGA-II for several, CMA-ES on request
  (it takes no constraints: an infeasible trial is told a value worse than any feasible one, by
  its violation). A sampler is made afresh for each trial, seeded by the search's seed and the
  number of trials finished: with one trial at a time, a resumed search samples what a search
  never stopped would have.
* **Concurrency.** With one worker, trials run one after another; with more, enough trials are
  in flight that the workers have the next batches of members queued when a batch ends.
"""

from __future__ import annotations

import math
import os
import socket
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .spec import TuneError, TuneSpec

#: The study's SQLite file in the output folder.
STUDY_FILE = "study.db"
#: Seconds between a running trial's heartbeats, and after which a silent trial is stale.
HEARTBEAT_SECONDS = 1
GRACE_SECONDS = 10
#: A journal file's running trial older than this (s) is taken for a killed process's.
JOURNAL_STALE_SECONDS = 600
#: The trial attribute that holds its outcome (:func:`outcome`).
OUTCOME = "outcome"
#: The trial attribute naming the process that runs it (``host``, ``pid``).
OWNER = "owner"
#: Trials in flight over every process of a study at most: only this close to the total can two
#: processes both ask for the last trials, so only then does a process check its trial's rank.
RACE_MARGIN = 64
#: Tries at opening a study whose tables another process is creating (a new SQLite file or database).
OPEN_ATTEMPTS = 5
#: CMA-ES, which takes no constraints, is told this (times one plus the violation) for an infeasible trial.
CMAES_INFEASIBLE = 1e12


def outcome(trial) -> dict:
    """What a finished trial was told besides its values (:class:`Told`'s ``attrs``, its ``violations``,
    ``seconds`` and the ``pid`` that ran it); empty for a trial not finished.

    Parameters
    ----------
    trial : optuna.trial.FrozenTrial
    """
    return trial.user_attrs.get(OUTCOME, {})


def is_feasible(trial) -> bool:
    """Whether a finished trial met every constraint in every scenario.

    Parameters
    ----------
    trial : optuna.trial.FrozenTrial
    """
    return bool(outcome(trial).get("feasible"))


def storage_url(storage: str | None, out: Path) -> str:
    """The study's storage: ``--storage`` as given, or the SQLite file in ``out``.

    Parameters
    ----------
    storage : str or None
    out : pathlib.Path
    """
    return storage or f"sqlite:///{(Path(out) / STUDY_FILE).resolve()}"


def open_storage(url: str):
    """Connect to a study storage, before any simulation.

    Parameters
    ----------
    url : str
        A database URL or ``journal:PATH``.

    Returns
    -------
    optuna.storages.BaseStorage

    Raises
    ------
    TuneError
        The storage cannot be reached or created (the message names it).
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        if url.startswith("journal:"):
            from optuna.storages.journal import JournalFileBackend

            return optuna.storages.JournalStorage(JournalFileBackend(url.removeprefix("journal:")))
        if "://" not in url:
            raise TuneError(f"--storage {url}: give a database URL (sqlite:///F, postgresql://…) or journal:PATH")
        for attempt in range(OPEN_ATTEMPTS):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                    storage = optuna.storages.RDBStorage(
                        url,
                        heartbeat_interval=HEARTBEAT_SECONDS,
                        grace_period=GRACE_SECONDS,
                        heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(),
                        engine_kwargs={"connect_args": {"timeout": 30}} if url.startswith("sqlite") else None,
                    )
                if url.startswith("sqlite"):
                    _write_ahead(storage.engine)
                return storage
            except Exception:  # two processes creating a new database's tables at once: one of them waits
                if attempt == OPEN_ATTEMPTS - 1:
                    raise
                time.sleep(0.2 * (attempt + 1))
        raise AssertionError("unreachable")
    except TuneError:
        raise
    except Exception as exc:  # the drivers raise their own errors for an unreachable server
        raise TuneError(
            f"--storage {_without_password(url)}: cannot open the study's storage ({_first_line(exc)})"
        ) from None


def _write_ahead(engine) -> None:
    """SQLite in write-ahead mode, synced at checkpoints: a trial's few commits cost microseconds,
    not a disk flush each, and a killed process still loses no committed trial."""
    from sqlalchemy import event

    def on_connect(connection, _record):
        cursor = connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    event.listen(engine, "connect", on_connect)
    engine.dispose()  # the connections made before the listener


def _without_password(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        return f"{scheme}://***@{rest.rsplit('@', 1)[1]}"
    return url


def _first_line(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def open_study(spec: TuneSpec, storage, directions: list[str] | None = None):
    """The spec's study in ``storage``: created, or loaded when its fingerprint matches.

    Parameters
    ----------
    spec : TuneSpec
    storage : optuna.storages.BaseStorage
        From :func:`open_storage`.
    directions : list of str, optional
        ``minimize`` / ``maximize`` per objective (default the spec's).

    Returns
    -------
    optuna.Study

    Raises
    ------
    TuneError
        The stored study was made from another spec: the message lists what differs.
    """
    import optuna

    directions = directions or [o.direction for o in spec.objectives]
    study = optuna.create_study(
        storage=storage,
        study_name=spec.name,
        directions=[optuna.study.StudyDirection[d.upper()] for d in directions],
        load_if_exists=True,
    )
    stored = study.user_attrs.get("fingerprint")
    if stored is None:
        study.set_user_attr("fingerprint", spec.fingerprint)
        study.set_user_attr("description", spec.description)
    elif stored != spec.fingerprint:
        what = differences(stored, spec.fingerprint)
        raise TuneError(f"{spec.source}: the study {spec.name!r} was made from another spec: {what}")
    if [d.name.lower() for d in study.directions] != directions:
        raise TuneError(f"{spec.source}: the study {spec.name!r} has other objective directions")
    return study


def differences(old, new, path: str = "") -> str:
    """The first few paths where two fingerprints differ, as one line.

    Parameters
    ----------
    old, new : object
        The stored fingerprint and the spec's.
    path : str, optional
        Where they sit.
    """
    found: list[str] = []

    def walk(a, b, where):
        if len(found) >= 4:
            return
        if isinstance(a, dict) and isinstance(b, dict):
            for key in sorted(set(a) | set(b), key=str):
                walk(a.get(key), b.get(key), f"{where}.{key}" if where else str(key))
        elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            for i, (x, y) in enumerate(zip(a, b)):
                walk(x, y, f"{where}[{i}]")
        elif a != b:
            found.append(f"{where}: stored {a!r}, now {b!r}")

    walk(old, new, path)
    return "; ".join(found) or "the stored fingerprint differs"


def make_sampler(name: str, seed: int):
    """A fresh Optuna sampler (TPE and NSGA-II read the constraints a trial was told, ``Trial.set_constraint``).

    Parameters
    ----------
    name : str
        ``tpe``, ``nsga2`` or ``cmaes``.
    seed : int
    """
    import optuna

    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)


@dataclass
class Told:
    """What a finished trial is told.

    Attributes
    ----------
    values : list of float
        Its objectives.
    violations : list of float
        Each constraint check's relative violation (≤ 0 holds).
    attrs : dict
        What the study keeps of it besides (user attributes).
    """

    values: list
    violations: list
    attrs: dict


class Search:
    """Trials asked of a study and told their outcome, until it holds ``total`` finished trials.

    Parameters
    ----------
    study : optuna.Study
        From :func:`open_study`.
    space : sequence of mlflc.tune.spec.Parameter
    total : int
        The finished trials the study is to hold (``--trials``), whoever ran them.
    sampler : str
    seed : int
    checks : sequence of str
        Names of the constraint checks, in the order of :attr:`Told.violations`.
    """

    def __init__(self, study, space, total: int, sampler: str, seed: int, checks=()):
        self.study = study
        self.space = list(space)
        self.total = total
        self.sampler = sampler
        self.seed = seed
        self.checks = list(checks)
        self.active: dict = {}  # trial number -> (trial, params)
        self._beats = 0.0

    def counts(self) -> tuple[int, int, int]:
        """Trials finished, running and queued (enqueued to run again), in the whole study."""
        import optuna

        state = optuna.trial.TrialState
        trials = self.study.get_trials(deepcopy=False, states=(state.COMPLETE, state.RUNNING, state.WAITING))
        finished = sum(t.state == state.COMPLETE for t in trials)
        waiting = sum(t.state == state.WAITING for t in trials)
        return finished, len(trials) - finished - waiting, waiting

    def ask(self):
        """The next trial and its parameters, or None while the study holds its total (finished or running).

        A queued trial (one that was failed, to run again) is asked first, whatever the count.
        """
        import optuna

        finished, running, waiting = self.counts()
        if not waiting and finished + running >= self.total:
            return None
        # Seeded by the trials before it: one at a time, a resumed search samples as one never stopped.
        self.study.sampler = make_sampler(self.sampler, (self.seed + finished + running) % 2**32)
        with warnings.catch_warnings():  # "heartbeat … supposed to be used with Study.optimize": kept here
            warnings.simplefilter("ignore", UserWarning)
            trial = self.study.ask()
        # Held, owned and beating at once: a stop from here on fails it (abandon); after a kill, a
        # process of this host fails it at once (its owner is gone), one of another host when it is stale.
        self.active[trial.number] = (trial, {}, time.perf_counter())
        trial.set_user_attr(OWNER, {"host": socket.gethostname(), "pid": os.getpid()})
        self._beat(trial)
        state = optuna.trial.TrialState
        if finished + running + RACE_MARGIN >= self.total:
            numbers = sorted(
                t.number for t in self.study.get_trials(deepcopy=False, states=(state.COMPLETE, state.RUNNING))
            )
            if numbers.index(trial.number) >= self.total:  # another process asked for the last one first
                trial.set_user_attr("surplus", True)
                self.study.tell(trial, state=state.FAIL)
                del self.active[trial.number]
                return None
        params = {}
        for p in self.space:
            if p.integer:
                params[p.key] = trial.suggest_int(p.key, int(p.low), int(p.high), log=p.log)
            else:
                params[p.key] = trial.suggest_float(p.key, p.low, p.high, log=p.log)
        self.active[trial.number] = (trial, params, self.active[trial.number][2])
        return trial, params

    def tell(self, number: int, told: Told) -> None:
        """Tell a trial its outcome (state COMPLETE).

        Parameters
        ----------
        number : int
            The trial's number.
        told : Told
        """
        trial, _, started = self.active.pop(number)
        # One attribute, one write: each is a round trip to the storage.
        trial.set_user_attr(
            OUTCOME,
            dict(told.attrs, violations=list(told.violations), seconds=time.perf_counter() - started, pid=os.getpid()),
        )
        if self.sampler != "cmaes":
            for name, value in zip(self.checks, told.violations):
                trial.set_constraint(name, value)
        values = list(told.values)
        if self.sampler == "cmaes" and any(v > 0 for v in told.violations):
            sign = 1.0 if self.study.direction.name == "MINIMIZE" else -1.0
            values = [sign * CMAES_INFEASIBLE * (1 + sum(max(v, 0) for v in told.violations if math.isfinite(v)))]
        self.study.tell(trial, values)

    def abandon(self) -> None:
        """Fail the trials in flight and queue their parameters again (a stop signal, an error)."""
        import optuna

        for trial, params, _ in list(self.active.values()):
            with _quietly():
                self.study.tell(trial, state=optuna.trial.TrialState.FAIL)
                if len(params) == len(self.space):  # one stopped while it was asked was never walked
                    self.study.enqueue_trial(params)
        self.active.clear()

    def heartbeat(self) -> None:
        """Keep the running trials' heartbeats (a database storage), at most once a second."""
        now = time.monotonic()
        if now - self._beats < HEARTBEAT_SECONDS:
            return
        self._beats = now
        for trial, _, _ in self.active.values():
            self._beat(trial)

    def _beat(self, trial) -> None:
        storage = self.study._storage  # Optuna gives no public handle to a trial's heartbeat
        if hasattr(storage, "record_heartbeat"):
            storage.record_heartbeat(trial._trial_id)

    def fail_stale(self) -> None:
        """Fail trials left running by processes that died (and queue them again).

        A trial whose owner was a process of this host that no longer runs is failed at once; one
        of another host, when its heartbeat stopped (:data:`GRACE_SECONDS`). A trial a process died
        asking for (with some of its parameters unsampled) was never walked: it is failed, not
        queued again.
        """
        import optuna

        from ..storage import orphaned

        state = optuna.trial.TrialState
        beating = hasattr(self.study._storage, "record_heartbeat")
        if beating:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                optuna.storages.fail_stale_trials(self.study)
        now = time.time()
        for t in self.study.get_trials(deepcopy=False, states=(state.RUNNING,)):
            age = now - (t.datetime_start.timestamp() if t.datetime_start else now)
            if t.number in self.active:
                continue
            dead = orphaned(t.user_attrs.get(OWNER))
            if len(t.params) < len(self.space) and (dead or age > GRACE_SECONDS):
                self.study.tell(t.number, state=state.FAIL)
            elif dead or (not beating and age > JOURNAL_STALE_SECONDS):
                self.study.tell(t.number, state=state.FAIL)
                self.study.enqueue_trial(t.params)

    def finished(self) -> bool:
        """The study holds its total of finished trials."""
        return self.counts()[0] >= self.total

    def wait_for_others(self) -> None:
        """Nothing to ask, nothing here in flight: wait for the other processes' trials (or their staleness)."""
        time.sleep(HEARTBEAT_SECONDS)
        self.fail_stale()


class _quietly:
    """Ignore an error of the storage while abandoning trials (the process is stopping)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        return exc_info[0] is not None and issubclass(exc_info[0], Exception)


def optimize(search: Search, evaluate: Callable[[dict], Told], progress=None) -> None:
    """Run trials one after another, each evaluated here by ``evaluate(params)``, to the study's total.

    What the walks' search does with one worker, for objectives that are not walks (a test's).

    Parameters
    ----------
    search : Search
    evaluate : callable
        ``evaluate(params) -> Told``.
    progress : callable, optional
        Called with the study after each trial.
    """
    search.fail_stale()
    try:
        while not search.finished():
            asked = search.ask()
            if asked is None:
                search.wait_for_others()
                continue
            trial, params = asked
            search.tell(trial.number, evaluate(params))
            if progress is not None:
                progress(search.study)
    except BaseException:
        search.abandon()
        raise
