"""The largest disturbance a walk survives: k-section on a batch predicate.

:func:`find_threshold` brackets the threshold by doubling and then narrows the bracket by
evaluating several candidates per round at once (k-section: ``per_round`` evenly spaced
candidates shrink the bracket ``per_round + 1``-fold), so that one round fills the workers
of an executor. The predicate takes a list of values and returns whether each survived.

Survival of a chaotic walk need not be monotone in the disturbance. The search keeps the
threshold defined either way: ``failed`` is the smallest value found to fail, ``survived``
the largest value below it found to survive, and ``non_monotone`` counts the values above
``failed`` that survived all the same.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

#: Candidates evaluated per round of the k-section (the bracket shrinks 8-fold per round).
PER_ROUND = 7

Predicate = Callable[[Sequence[float]], Sequence[bool]]


@dataclass
class Threshold:
    """The result of :func:`find_threshold` (values in the predicate's unit).

    Attributes
    ----------
    survived : float
        Largest value survived with every smaller value tried surviving too.
    failed : float
        Smallest value found to fail (``inf`` when nothing up to ``cap`` failed).
    tolerance : float
        The search stopped once ``failed − survived ≤ tolerance``.
    evaluations : int
        Values tried.
    rounds : int
    non_monotone : int
        Values above ``failed`` that survived.
    """

    survived: float
    failed: float
    tolerance: float
    evaluations: int
    rounds: int
    non_monotone: int

    @property
    def bounded(self) -> bool:
        """A failing value was found below the cap."""
        return bool(np.isfinite(self.failed))


def find_threshold(
    survives: Predicate, tolerance: float, first: float, cap: float, per_round: int = PER_ROUND
) -> Threshold:
    """The threshold of ``survives`` on (0, cap], to ``tolerance``.

    Parameters
    ----------
    survives : callable
        ``survives(values) -> list of bool``; the caller has checked that 0 survives.
    tolerance : float
        Width of the final bracket (> 0).
    first : float
        Smallest candidate of the doubling that brackets the threshold (> 0).
    cap : float
        Largest value tried; if it survives, ``failed`` is ``inf``.
    per_round : int
        Candidates per round (≥ 1).
    """
    if not (tolerance > 0 and first > 0 and cap >= first and per_round >= 1):
        raise ValueError("find_threshold needs tolerance > 0, 0 < first <= cap and per_round >= 1")
    tried: dict[float, bool] = {}
    rounds = 0

    def evaluate(values) -> None:
        nonlocal rounds
        fresh = [float(v) for v in values if float(v) not in tried]
        rounds += 1
        tried.update(zip(fresh, (bool(ok) for ok in survives(fresh))))

    lo, hi = 0.0, float("inf")
    guess = float(first)
    while not np.isfinite(hi):
        evaluate(np.unique(np.minimum(guess * 2.0 ** np.arange(per_round), cap)))
        lo, hi = _bracket(tried, lo)
        if not np.isfinite(hi):
            if lo >= cap:
                break
            guess = 2 * lo
    while np.isfinite(hi) and hi - lo > tolerance:
        evaluate(np.linspace(lo, hi, per_round + 2)[1:-1])
        lo, hi = _bracket(tried, lo)
    return Threshold(
        survived=lo,
        failed=hi,
        tolerance=tolerance,
        evaluations=len(tried),
        rounds=rounds,
        non_monotone=sum(1 for v, ok in tried.items() if ok and v > hi),
    )


def _bracket(tried: dict, lo: float) -> tuple[float, float]:
    """(largest survivor below the smallest failure, the smallest failure) of the values tried so far."""
    failures = [v for v, ok in tried.items() if not ok]
    hi = min(failures, default=float("inf"))
    survivors = [v for v, ok in tried.items() if ok and v < hi]
    return max([lo, *survivors]), hi
