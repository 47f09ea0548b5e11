"""Evaluating claims: run each needed experiment once as an ensemble, then every check on it.

A check holds or not for each member of an ensemble (for a comparison, member m of one
experiment against member m of the other: both start from the same perturbations); it passes
when it holds for at least its ``fraction`` of the members. A claim's verdict is ``holds``
when every check passes, ``does not`` when none does, ``partly`` otherwise. A check whose 95 %
Wilson interval contains its fraction is undecided: other starts, or another build's rounding,
could make it go the other way, so a claim allows every verdict its undecided checks could give,
and it is as expected when the expected verdict is among them. Every measured number here comes
from the runs; the claims file gives only the predicates and the printed numbers they are
compared with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..ensemble import wilson_interval
from ..metrics import parse_metric_key, select
from ..status import RunStatus
from .claims import STEP_UNITS, Check, Claim

#: |FSC output| that counts as zero on Lemma 1's switching line (rounding of the inference).
SWITCHING_LINE_TOLERANCE = 1e-12
#: Points along the switching line E_e + E_c = 0 where the FSC is evaluated.
SWITCHING_LINE_POINTS = 2001
#: Slack in comparing a share of members with a check's fraction (3/4 of 16 members is 0.75).
SHARE_TOLERANCE = 1e-12


def _verdict(passed: int, checks: int) -> str:
    if checks == 0:
        return "not checkable"
    return "holds" if passed == checks else "does not" if passed == 0 else "partly"


@dataclass
class CheckResult:
    """One check evaluated over an ensemble (or once, for a design, rule or stability check).

    Attributes
    ----------
    text : str
        What was checked, in words.
    held : int
        Members (or evaluations) for which it held.
    members : int
    required : float
        The fraction of members it must hold for.
    observed : str
        What the runs gave, in words: median [interquartile range] and range over members.
    values : list of float
        The measured value per member (NaN where there is none), for the JSON report.
    """

    text: str
    held: int
    members: int
    required: float
    observed: str
    values: list = field(default_factory=list)

    @property
    def fraction(self) -> float:
        """The share of members the check held for."""
        return self.held / self.members

    @property
    def interval(self) -> tuple[float, float]:
        """95 % Wilson interval of the fraction of members for which the check holds."""
        return wilson_interval(self.held, self.members)

    @property
    def passed(self) -> bool:
        """Whether that share reaches the fraction required."""
        return self.fraction >= self.required - SHARE_TOLERANCE

    @property
    def decided(self) -> bool:
        """Whether the runs settle the check: its interval lies on one side of the required share.

        A check that must hold for every member, and one evaluated once (a design, the rule
        table), are settled by what was run.
        """
        if self.members == 1 or self.required >= 1.0:
            return True
        low, high = self.interval
        return low >= self.required - SHARE_TOLERANCE or high < self.required - SHARE_TOLERANCE

    def as_json(self) -> dict:
        """The check's result as JSON-ready data, for the report."""
        from ..metrics import json_value

        low, high = self.interval
        return {
            "check": self.text,
            "held": self.held,
            "members": self.members,
            "required": self.required,
            "fraction": self.fraction,
            "interval": [low, high],
            "passed": self.passed,
            "decided": self.decided,
            "observed": self.observed,
            "values": [json_value(v) for v in self.values],
        }


@dataclass
class ClaimResult:
    """A claim with its evaluated checks and the verdict they give.

    Attributes
    ----------
    claim : Claim
        The claim.
    checks : list of CheckResult
        Its checks, evaluated.
    """

    claim: Claim
    checks: list

    @property
    def verdict(self) -> str:
        """The verdict of the checks as measured."""
        return _verdict(sum(c.passed for c in self.checks), len(self.checks))

    @property
    def verdicts(self) -> list[str]:
        """Every verdict the runs allow, the measured one first: undecided checks
        (:attr:`CheckResult.decided`) counted as passing and as failing."""
        settled = sum(c.passed for c in self.checks if c.decided)
        undecided = sum(not c.decided for c in self.checks)
        allowed = {_verdict(settled + k, len(self.checks)) for k in range(undecided + 1)}
        return [self.verdict, *sorted(allowed - {self.verdict})]

    @property
    def as_expected(self) -> bool:
        """Whether the verdict expected in the claims file is one the runs allow."""
        return self.claim.expected in self.verdicts

    def as_json(self) -> dict:
        """The claim and its checks' results as JSON-ready data, for the report."""
        c = self.claim
        return {
            "id": c.id,
            "where": c.where,
            "quote": c.quote,
            "paper": c.paper,
            "expected": c.expected,
            "verdict": self.verdict,
            "verdicts": self.verdicts,
            "as_expected": self.as_expected,
            "reason": c.reason,
            "checks": [r.as_json() for r in self.checks],
        }


def spread_text(values, unit: str = "", digits: int = 4) -> str:
    """``median [q25–q75], min–max`` of the finite values, or a note that there are none.

    Parameters
    ----------
    values : array_like
        One value per member.
    unit : str, optional
        Their unit (``1`` and empty are left out).
    digits : int, optional
        Significant digits.

    Returns
    -------
    str
        The text; one value alone when all are equal, with how many members have none.
    """
    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    suffix = f" {unit}" if unit and unit != "1" else ""
    if finite.size == 0:
        return "no value"
    if finite.size == 1 or np.ptp(finite) == 0:
        text = f"{finite[0]:.{digits}g}{suffix}"
        return text if finite.size == v.size else f"{text} ({v.size - finite.size} without a value)"
    q25, median, q75 = np.quantile(finite, [0.25, 0.5, 0.75])
    text = (
        f"{median:.{digits}g} [{q25:.{digits}g}–{q75:.{digits}g}], "
        f"range {finite.min():.{digits}g}–{finite.max():.{digits}g}{suffix}"
    )
    return text if finite.size == v.size else f"{text} ({v.size - finite.size} without a value)"


def metric_values(ensemble, key: str) -> tuple[np.ndarray, str]:
    """A metric's value per member (a vector metric without an index: its worst component) and its unit.

    Parameters
    ----------
    ensemble : mlflc.ensemble.EnsembleResult
        The ensemble.
    key : str
        A metric, ``NAME[i]``, or a vector metric's name.

    Returns
    -------
    values : ndarray
        Per member.
    unit : str
        The metric's unit.
    """
    metric, index = parse_metric_key(key)
    return select(ensemble.metrics[metric.name], metric, index), metric.unit


def within(values: np.ndarray, low, high) -> np.ndarray:
    """Which values are finite and within ``low`` and ``high`` (each None for no bound).

    Parameters
    ----------
    values : ndarray
        One value per member.
    low : float or None
        The smallest value allowed.
    high : float or None
        The largest value allowed.

    Returns
    -------
    ndarray of bool
        Per member.
    """
    ok = np.isfinite(values)
    if low is not None:
        ok &= values >= low
    if high is not None:
        ok &= values <= high
    return ok


def step_statistic(steps: dict, field_name: str, stat: str, window=None) -> float:
    """A statistic of one member's touchdown rows, optionally those whose touchdown falls in ``window`` (s).

    ``trend`` is the least-squares slope per step; ``spread`` is max − min. NaN when the
    member has too few steps (two for a trend or spread, one otherwise).

    Parameters
    ----------
    steps : dict of str to ndarray
        The member's touchdown rows: ``time`` and the fields.
    field_name : str
        ``duration``, ``length`` or ``hip_height``.
    stat : str
        ``mean``, ``min``, ``max``, ``spread`` or ``trend``.
    window : sequence of 2 float, optional
        The touchdowns' time window, s.

    Returns
    -------
    float
        The statistic, in the field's unit (per step for a trend).
    """
    time = np.asarray(steps.get("time", []), dtype=float)
    values = np.asarray(steps.get(field_name, []), dtype=float)
    if window is not None:
        keep = (time >= window[0]) & (time <= window[1])
        values = values[keep]
    if values.size < (2 if stat in ("trend", "spread") else 1):
        return math.nan
    if stat == "trend":
        return float(np.polyfit(np.arange(values.size), values, 1)[0])
    if stat == "spread":
        return float(values.max() - values.min())
    if stat == "min":
        return float(values.min())
    return float(values.max() if stat == "max" else values.mean())


def evaluate_check(check: Check, ensembles: dict, stability: dict) -> CheckResult:
    """Evaluate one check on the experiments' ensembles (and stability results) already run.

    Parameters
    ----------
    check : Check
        The check.
    ensembles : dict of str to mlflc.ensemble.EnsembleResult
        The ensembles run, by experiment name.
    stability : dict of str to mlflc.stability.StabilityResult
        The stability analyses, by experiment name.

    Returns
    -------
    CheckResult
        How many members it held for, and what they gave.
    """
    f = check.fields
    text = check.text()
    if check.kind == "design":
        return _design_check(check, text)
    if check.kind == "fsc_switching_line":
        return _switching_line_check(check, text)
    if check.kind == "stability":
        result = stability[f["experiment"]]
        fit, fd = result.multipliers_fit, result.multipliers_fd
        observed = (
            f"max |λ| {fit.describe()} by least squares over {result.fit.runs} starts, "
            f"{fd.describe()} by finite differences: {result.verdict}"
        )
        held = int(result.verdict == "orbitally stable")
        return CheckResult(text, held, 1, check.fraction, observed, [fit.max_modulus, fd.max_modulus])
    ensemble = ensembles[f["experiment"]]
    if check.kind == "walks":
        ok = ensemble.status == RunStatus.COMPLETED
        labels = [RunStatus(int(s)).label for s in ensemble.status]
        tally = {label: labels.count(label) for label in dict.fromkeys(labels)}
        observed = ", ".join(f"{n} {label}" for label, n in tally.items())
        return CheckResult(text, int(ok.sum()), ok.size, check.fraction, observed, ok.astype(float).tolist())
    if check.kind in ("bound", "value"):
        values, unit = metric_values(ensemble, f["metric"])
        if check.kind == "bound":
            ok = within(values, f.get("min"), f.get("max"))
        else:
            tolerance = f.get("rtol", 0.1) * abs(f["value"])
            ok = np.isfinite(values) & (np.abs(values - f["value"]) <= tolerance)
        return CheckResult(text, int(ok.sum()), ok.size, check.fraction, spread_text(values, unit), values.tolist())
    if check.kind == "compare":
        values, unit = metric_values(ensemble, f["metric"])
        other, _ = metric_values(ensembles[f["than"]], f["metric"])
        if other.size != values.size:
            raise ValueError(f"compare: {f['experiment']} and {f['than']} have different member counts")
        scaled = f.get("factor", 1.0) * other
        ok = np.isfinite(values) & np.isfinite(other) & ((values < scaled) if f["op"] == "<" else (values > scaled))
        observed = f"{f['experiment']} {spread_text(values, unit)}; {f['than']} {spread_text(other, unit)}"
        return CheckResult(text, int(ok.sum()), ok.size, check.fraction, observed, values.tolist())
    if check.kind == "steps":
        values = np.array([step_statistic(s, f["field"], f["stat"], f.get("window")) for s in ensemble.steps])
        unit = STEP_UNITS[f["field"]] + ("/step" if f["stat"] == "trend" else "")
        ok = within(values, f.get("min"), f.get("max"))
        return CheckResult(text, int(ok.sum()), ok.size, check.fraction, spread_text(values, unit), values.tolist())
    # step_count
    low, high = f["count"]
    counts = np.array([_short_steps(s, f["window"], f["duration_below"]) for s in ensemble.steps], dtype=float)
    ok = (counts >= low) & (counts <= high)
    return CheckResult(text, int(ok.sum()), ok.size, check.fraction, spread_text(counts, "steps"), counts.tolist())


def _short_steps(steps: dict, window, below: float) -> int:
    time = np.asarray(steps.get("time", []), dtype=float)
    duration = np.asarray(steps.get("duration", []), dtype=float)
    return int(np.count_nonzero((time >= window[0]) & (time <= window[1]) & (duration < below)))


def _design_check(check: Check, text: str) -> CheckResult:
    from ..design import characteristic_polynomial, parse_pole, scaling_factors
    from ..paper import NORMALIZATION

    f = check.fields
    poles = [parse_pole(p) for p in f["poles"]]
    atol = f.get("atol", 0.05)
    if "coefficients" in f:
        measured = characteristic_polynomial(poles)
        printed = np.asarray(f["coefficients"], dtype=float)
        label = "coefficients"
    else:
        measured = scaling_factors(poles) * NORMALIZATION
        printed = np.asarray(f["scaling_times_62_8"], dtype=float)
        label = "scaling factors × 62.8"
    if measured.shape != printed.shape:
        raise ValueError(f"design check: {printed.size} printed numbers for {measured.size} computed")
    deviation = float(np.max(np.abs(measured - printed)))
    shown = np.round(measured, 4).tolist()
    observed = f"{label} {shown}; largest difference from the printed numbers {deviation:.4g}"
    return CheckResult(text, int(deviation <= atol), 1, check.fraction, observed, [deviation])


def _switching_line_check(check: Check, text: str) -> CheckResult:
    from ..fuzzy import fsc

    e = np.linspace(-1.0, 1.0, SWITCHING_LINE_POINTS)
    largest = float(np.max(np.abs(fsc(e, -e))))
    observed = f"largest |FSC output| at {SWITCHING_LINE_POINTS} points of E_e + E_c = 0: {largest:.3g}"
    return CheckResult(text, int(largest <= SWITCHING_LINE_TOLERANCE), 1, check.fraction, observed, [largest])


def evaluate_claims(claims: list, ensembles: dict, stability: dict) -> list[ClaimResult]:
    """Every claim's checks on the ensembles (name → EnsembleResult) and stability results (name → StabilityResult).

    Parameters
    ----------
    claims : list of Claim
        The claims to evaluate.
    ensembles : dict of str to mlflc.ensemble.EnsembleResult
        The ensembles run, by experiment name.
    stability : dict of str to mlflc.stability.StabilityResult
        The stability analyses, by experiment name.

    Returns
    -------
    list of ClaimResult
        One per claim, in order.
    """
    return [ClaimResult(c, [evaluate_check(k, ensembles, stability) for k in c.checks]) for c in claims]
