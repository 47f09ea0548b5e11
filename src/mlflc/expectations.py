"""Expectations of an experiment (``expect:``): what a CI job wants a run to show.

Each expectation is a status, or a metric within ``min``/``max``, that a ``fraction`` of the
members of an ensemble must satisfy (the run itself for a single run). ``mlflc run`` exits 5
when one fails and says which; ``--junit FILE`` writes one test case per experiment and per
expectation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .metrics import parse_metric_key, select
from .status import RunStatus


@dataclass
class Outcome:
    """One expectation evaluated: how many members satisfied it, and whether that is enough.

    Attributes
    ----------
    text : str
        The expectation as written (:meth:`mlflc.config.Expectation.text`).
    satisfied : int
        Members that satisfied it.
    members : int
        Members of the ensemble (1 for a single run).
    required : float
        The fraction of members that must satisfy it, in (0, 1].
    values : ndarray, shape (members,)
        The metric's value per member (empty for a status expectation).
    """

    text: str
    satisfied: int
    members: int
    required: float
    values: np.ndarray

    @property
    def fraction(self) -> float:
        """The fraction of members that satisfied the expectation."""
        return self.satisfied / self.members

    @property
    def passed(self) -> bool:
        """Whether :attr:`fraction` reaches :attr:`required` (to within rounding)."""
        return self.fraction >= self.required - 1e-12

    def message(self) -> str:
        """One line for the terminal and the JUnit report: the expectation, the count and the
        observed median and range of finite values."""
        shown = np.asarray(self.values, dtype=float)
        observed = ""
        if shown.size and np.issubdtype(shown.dtype, np.floating):
            finite = shown[np.isfinite(shown)]
            if finite.size:
                observed = f"; observed {np.median(finite):.4g} (median), {finite.min():.4g} to {finite.max():.4g}"
        return f"{self.text}: {self.satisfied} of {self.members} members{observed}"


def evaluate(expectations, ensemble) -> list[Outcome]:
    """Evaluate ``expectations`` (:class:`mlflc.config.Expectation`) on an :class:`mlflc.ensemble.EnsembleResult`.

    Parameters
    ----------
    expectations : sequence of mlflc.config.Expectation
        The experiment's ``expect:`` list.
    ensemble : mlflc.ensemble.EnsembleResult
        The run's members, their statuses and metrics.

    Returns
    -------
    list of Outcome
        One per expectation, in order. A metric expectation is satisfied by a finite value
        within ``min`` and ``max``; a status expectation by that status.
    """
    outcomes = []
    for expectation in expectations:
        if expectation.status is not None:
            wanted = RunStatus.from_label(expectation.status)
            ok = ensemble.status == wanted
            values = np.array([], dtype=float)
        else:
            metric, index = parse_metric_key(expectation.metric)
            values = select(ensemble.metrics[metric.name], metric, index)
            ok = np.isfinite(values)
            if expectation.min is not None:
                ok &= values >= expectation.min
            if expectation.max is not None:
                ok &= values <= expectation.max
        outcomes.append(
            Outcome(expectation.text(), int(np.count_nonzero(ok)), ensemble.members, expectation.fraction, values)
        )
    return outcomes


def junit_xml(suite: str, cases: list[dict]) -> str:
    """JUnit XML of test cases ``{name, classname, time, failure (message or None)}``.

    Parameters
    ----------
    suite : str
        The test suite's name.
    cases : list of dict
        One per test case: ``name``, ``classname``, optionally ``time`` (s) and ``failure``
        (the message of a failed case, else None or absent).

    Returns
    -------
    str
        The XML document, one test case per line.
    """
    from xml.sax.saxutils import escape, quoteattr

    failures = sum(1 for c in cases if c.get("failure"))
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<testsuites><testsuite name={quoteattr(suite)} tests="{len(cases)}" failures="{failures}">',
    ]
    for case in cases:
        head = (
            f"<testcase classname={quoteattr(case['classname'])} name={quoteattr(case['name'])} "
            f'time="{case.get("time", 0.0):.3f}"'
        )
        if case.get("failure"):
            lines.append(
                f"{head}><failure message={quoteattr(case['failure'])}>{escape(case['failure'])}</failure></testcase>"
            )
        else:
            lines.append(f"{head}/>")
    lines.append("</testsuite></testsuites>")
    return "\n".join(lines) + "\n"
