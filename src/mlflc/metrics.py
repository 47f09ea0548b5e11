"""Run metrics: one registry of every metric, the kernel's accumulators, and their evaluation.

Every metric comes from accumulators the kernel updates at every integration step
(:func:`accumulate`), so the stored series' thinning (``simulation.record_every``) never
changes them. :data:`METRICS` is the one definition of each metric's name, unit, shape and
which direction is better; the run file, the sweep file, the CLI and the plots read it.

============================  ==========  ==========================================================
name                          unit        definition
============================  ==========  ==========================================================
``performance_index``         1           Eq. (4) with E6: ∫xᵀQx dt / (|x|maxᵀ|x|max)
                                          + ∫TᵀRT dt / (|T|maxᵀ|T|max), x = Y − Y_d, |·|max
                                          per-component maxima over the run (scale-free, E13)
``rms_error_deg``             deg         (3,) time-RMS of θi − θi*
``max_error_deg``             deg         (3,) max |θi − θi*|
``rise_time``                 s           (3,) E7: |error| from 90 % to 10 % of its initial value
                                          (NaN when a joint starts on the reference or never gets there)
``steps``                     1           support exchanges
``distance``                  m           hip displacement along x
``mean_speed``                m/s         distance / simulated time
``peak_torque``               N·m         (3,) max |T| per motor [ankle, hip–torso, hip–swing]
``energy``                    J           ∫ |T · ω_rel| dt, ω_rel = Bᵀ q̇ (the joints' relative rates)
``absolute_index``            1           E13's absolute tracking index: (1/t) ∫ [Σ (e_θi/tol_θ)²
                                          + Σ (e_ωi/tol_ω)² + Σ (T_i/tol_T,i)²] dt, the three terms
                                          also stored alone (``_angle``, ``_rate``, ``_torque``);
                                          tolerances under ``metrics:`` (1°, 10°/s, G_u by default)
``cost_of_transport``         1           energy / (m_total g distance); NaN without forward travel
``rms_torque``                N·m         (3,) time-RMS of each motor's torque
``time_at_limit``             1           (3,) fraction of time a motor sits at its torque limit
``torque_variation``          N·m/s       (3,) total variation of each motor's torque per second
                                          (chattering)
``lemma3_holds``              1           (3,) fraction of control updates where Lemma 3's condition
                                          G_l,u > |F_l|/g_ℓ holds for surface l (E18)
``lemma3_min_margin``         N·m         (3,) smallest G_l,u − |F_l|/g_ℓ (−inf where g_ℓ ≤ 0)
``lemma3_needed_gain_p95``    N·m         (3,) 95th percentile of the gain |F_l|/g_ℓ surface l needs
``lemma3_g_lower_min``        s/(kg·m²)   smallest g_ℓ along the run
``boundary_layer``            1           (3,) fraction of control updates Γ_l spends unsaturated,
                                          inside its boundary layer
``wall_time``                 s           kernel time
``steps_per_second``          1/s         RK4 steps per second of wall time
============================  ==========  ==========================================================

The per-integration-step metrics use the torque the motors apply (after any limit and lag);
the Lemma 3 metrics are evaluated at the control rate, on the true (not the measured) state.

Examples
--------
A vector metric without a component ranks by its worst one:

>>> metric, index = parse_metric_key("rms_error_deg")
>>> metric.unit, metric.better, index
('deg', 'lower', None)
>>> select([[1.0, 4.0, 2.0], [3.0, 0.5, 0.5]], metric, index)
array([4., 3.])
>>> select([[1.0, 4.0, 2.0], [3.0, 0.5, 0.5]], *parse_metric_key("rms_error_deg[0]"))
array([1., 3.])

Eq. (4) as read in E6 is scale-free (E13): doubling every error and torque leaves it as it is.

>>> import numpy as np
>>> x_sq, t_sq, x_max, t_max = np.full(6, 0.5), np.full(3, 2.0), np.ones(6), np.ones(3)
>>> round(performance_index(x_sq, t_sq, x_max, t_max, np.ones(6), np.ones(3)), 6)
2.5
>>> round(performance_index(4 * x_sq, 4 * t_sq, 2 * x_max, 2 * t_max, np.ones(6), np.ones(3)), 6)
2.5
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import jit
from .lemma3 import GAIN_BINS, gain_bin, gain_percentiles
from .model import P_G, P_M1, P_M2, P_M3
from .schema import Slots


@dataclass(frozen=True)
class Metric:
    """One metric of a run.

    Attributes
    ----------
    name : str
        As the files, the CLI and ``--metric`` name it.
    unit : str
        UDUNITS-style text (``1`` for dimensionless).
    shape : {"scalar", "link", "motor"}
        A number, or one value per link (stance, torso, swing) or per motor.
    better : {"lower", "higher", None}
        Which direction ranks a design better; None for descriptive metrics.
    description : str
        One line, the ``long_name`` of the files' variables.
    """

    name: str
    unit: str
    shape: str
    better: str | None
    description: str

    @property
    def is_vector(self) -> bool:
        """Whether the metric has one value per link or per motor (shape (3,)) rather than one."""
        return self.shape != "scalar"


#: Every metric of a run, in the order they are printed and stored.
METRICS = (
    Metric("performance_index", "1", "scalar", "lower", "performance index of Eq. (4), as read in E6"),
    Metric("rms_error_deg", "deg", "link", "lower", "time-RMS of the angle tracking error"),
    Metric("max_error_deg", "deg", "link", "lower", "largest angle tracking error"),
    Metric("rise_time", "s", "link", "lower", "time for |error| to fall from 90 % to 10 % of its initial value (E7)"),
    Metric("steps", "1", "scalar", "higher", "support exchanges"),
    Metric("distance", "m", "scalar", "higher", "hip displacement along x"),
    Metric("mean_speed", "m/s", "scalar", "higher", "distance over simulated time"),
    Metric("peak_torque", "N*m", "motor", "lower", "largest |T| per motor"),
    Metric("energy", "J", "scalar", "lower", "motor work, integral of |T . omega_rel| dt"),
    Metric("absolute_index", "1", "scalar", "lower", "absolute tracking index per second of walk (E13)"),
    Metric("absolute_index_angle", "1", "scalar", "lower", "angle-error term of the absolute index"),
    Metric("absolute_index_rate", "1", "scalar", "lower", "rate-error term of the absolute index"),
    Metric("absolute_index_torque", "1", "scalar", "lower", "torque term of the absolute index"),
    Metric("cost_of_transport", "1", "scalar", "lower", "energy over (total mass x g x distance)"),
    Metric("rms_torque", "N*m", "motor", "lower", "time-RMS of each motor's torque"),
    Metric("time_at_limit", "1", "motor", "lower", "fraction of time a motor sits at its torque limit"),
    Metric("torque_variation", "N*m/s", "motor", "lower", "total variation of motor torque per second"),
    Metric("lemma3_holds", "1", "link", "higher", "fraction of control updates where Lemma 3's condition holds (E18)"),
    Metric("lemma3_min_margin", "N*m", "link", "higher", "smallest margin G_l,u - |F_l|/g_l of Lemma 3"),
    Metric("lemma3_needed_gain_p95", "N*m", "link", "lower", "95th percentile of the gain Lemma 3 needs"),
    Metric("lemma3_g_lower_min", "s/(kg*m^2)", "scalar", "higher", "smallest g_l = lambda_min(C0^T G) of Lemma 3"),
    Metric("boundary_layer", "1", "link", "higher", "fraction of control updates inside the FSC boundary layer"),
    Metric("wall_time", "s", "scalar", "lower", "wall time of the compiled kernel"),
    Metric("steps_per_second", "1/s", "scalar", "higher", "RK4 steps per second of kernel wall time"),
)
BY_NAME = {m.name: m for m in METRICS}
#: The metric that ranks designs unless another is asked for (sweep summaries, ``--top``, sweep
#: figures): the absolute index compares designs on a fixed scale, where the paper's PI, divided
#: by each design's own initial errors, does not (E13).
RANKING_METRIC = "absolute_index"


def parse_metric_key(key: str) -> tuple[Metric, int | None]:
    """A metric and a component from text: ``steps``, ``rms_error_deg[0]``, or a vector metric's
    name alone (its worst component, see :func:`select`).

    Parameters
    ----------
    key : str
        The metric's name, optionally followed by a component index 0–2 in brackets.

    Returns
    -------
    metric : Metric
    index : int or None
        The component, None for a scalar metric or a vector metric's name alone.

    Raises
    ------
    ValueError
        An unknown metric or component, with the choices in the message.
    """
    import re

    match = re.fullmatch(r"\s*([a-z0-9_]+)\s*(?:\[\s*(\d)\s*\])?\s*", key)
    metric = BY_NAME.get(match.group(1)) if match else None
    index = int(match.group(2)) if match and match.group(2) is not None else None
    if metric is None or (index is not None and (not metric.is_vector or index > 2)):
        choices = ", ".join(m.name + ("[0-2]" if m.is_vector else "") for m in METRICS)
        raise ValueError(f"unknown metric {key!r}; choose one of {choices}")
    return metric, index


def select(values, metric: Metric, index: int | None) -> np.ndarray:
    """One metric's values over rows (members, designs) from an (n,) or (n, 3) array.

    A vector metric without an index gives its worst component: the largest value where lower
    is better, the smallest where higher is better.

    Parameters
    ----------
    values : array_like, shape (n,) or (n, 3)
        The metric's values, one row per member or design.
    metric : Metric
    index : int or None
        The component of a vector metric (:func:`parse_metric_key`).

    Returns
    -------
    ndarray, shape (n,)
        NaN components are left out of the worst; a row of NaN stays NaN.
    """
    import warnings

    data = np.asarray(values, dtype=float)
    if not metric.is_vector:
        return data
    if index is not None:
        return data[:, index]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows stay NaN
        return np.nanmin(data, axis=1) if metric.better == "higher" else np.nanmax(data, axis=1)


#: Metrics that measure the machine, not the design (excluded from exact comparisons).
TIMING_METRICS = ("wall_time", "steps_per_second")

#: Layout of the accumulator vector the kernel updates (one float array).
ACCUMULATORS = Slots(
    x_sq=6,  # ∫ x_i² dt, in the paper's ordering of Y
    t_sq=3,  # ∫ T_i² dt
    x_max=6,  # max |x_i|
    t_max=3,  # max |T_i|
    energy=1,  # ∫ |T · ω_rel| dt
    rise90=3,  # time |error_i| first reached 90 % of its initial value
    rise10=3,  # ... 10 %
    e0=3,  # initial |error_i|
    prev_abs=3,  # |error_i| at the previous step
    at_limit=3,  # time at the torque limit, s
    variation=3,  # Σ |ΔT_i| over integration steps, N·m
    prev_torque=3,  # T_i at the previous step
    updates=1,  # control updates evaluated for Lemma 3
    holds=3,  # updates where Lemma 3's condition holds
    min_margin=3,  # smallest margin, N·m
    inside=3,  # updates inside the boundary layer
    g_min=1,  # smallest g_ℓ
    histogram=3 * (GAIN_BINS + 2),  # needed-gain histograms, 3 × (GAIN_BINS + 2)
)
(
    ACC_X_SQ,
    ACC_T_SQ,
    ACC_X_MAX,
    ACC_T_MAX,
    ACC_ENERGY,
    ACC_RISE90,
    ACC_RISE10,
    ACC_E0,
    ACC_PREV_ABS,
    ACC_AT_LIMIT,
    ACC_VARIATION,
    ACC_PREV_TORQUE,
    ACC_UPDATES,
    ACC_HOLDS,
    ACC_MIN_MARGIN,
    ACC_INSIDE,
    ACC_G_MIN,
    ACC_HISTOGRAM,
) = ACCUMULATORS.offsets()
N_ACC = ACCUMULATORS.size

#: A torque within this relative distance of its limit counts as at the limit.
LIMIT_TOLERANCE = 1e-9


def new_accumulators() -> np.ndarray:
    """A fresh accumulator vector (:func:`start_accumulators` sets the rise-time slots)."""
    acc = np.zeros(N_ACC)
    acc[ACC_MIN_MARGIN : ACC_MIN_MARGIN + 3] = np.inf
    acc[ACC_G_MIN] = np.inf
    return acc


@jit(inline=True)
def start_accumulators(acc, angle_errors, torque):
    """Record the initial |error| of each joint (E7), mark the rise-time crossings as not yet
    seen, and the first applied torque (from which the torque's variation is counted).

    Parameters
    ----------
    acc : ndarray, shape (N_ACC,)
        The accumulators (layout :data:`ACCUMULATORS`), updated in place.
    angle_errors : tuple of 3 float
        θi − θi* at t = 0, rad.
    torque : tuple of 3 float
        The motor torques applied at t = 0, N·m.
    """
    for i in range(3):
        e0 = abs(angle_errors[i])
        acc[ACC_E0 + i] = e0
        acc[ACC_PREV_ABS + i] = e0
        acc[ACC_RISE90 + i] = np.nan
        acc[ACC_RISE10 + i] = np.nan
        acc[ACC_PREV_TORQUE + i] = torque[i]


@jit(inline=True)
def _first_crossing(acc, slot, level, before, after, t, dt):
    """Record (once) the time |error| first falls to ``level``, interpolated within the step."""
    if np.isnan(acc[slot]) and after <= level:
        w = (before - level) / (before - after) if before != after else 1.0
        acc[slot] = t - dt + w * dt


@jit(inline=True)
def accumulate(acc, error, torque, rates, t, dt, limit):
    """Add one integration step to the accumulators.

    Parameters
    ----------
    acc : ndarray, shape (N_ACC,)
        The accumulators (layout :data:`ACCUMULATORS`), updated in place.
    error : tuple of 6 float
        x = Y − Y_d at the end of the step, paper's ordering (rad, rad/s).
    torque : tuple of 3 float
        Motor torques applied over the step, N·m.
    rates : tuple of 3 float
        θ̇1, θ̇2, θ̇3 at the end of the step, rad/s.
    t, dt : float
        Time at the end of the step and its length, s.
    limit : tuple of 3 float
        The motors' torque limits, N·m (inf for none).
    """
    for i in range(6):
        ax = abs(error[i])
        if ax > acc[ACC_X_MAX + i]:
            acc[ACC_X_MAX + i] = ax
        acc[ACC_X_SQ + i] += error[i] * error[i] * dt
    for i in range(3):
        at = abs(torque[i])
        if at > acc[ACC_T_MAX + i]:
            acc[ACC_T_MAX + i] = at
        acc[ACC_T_SQ + i] += torque[i] * torque[i] * dt
        e0 = acc[ACC_E0 + i]
        ae = abs(error[2 * i])
        if e0 > 0.0:
            _first_crossing(acc, ACC_RISE90 + i, 0.9 * e0, acc[ACC_PREV_ABS + i], ae, t, dt)
            _first_crossing(acc, ACC_RISE10 + i, 0.1 * e0, acc[ACC_PREV_ABS + i], ae, t, dt)
        acc[ACC_PREV_ABS + i] = ae
        if at >= limit[i] * (1.0 - LIMIT_TOLERANCE):
            acc[ACC_AT_LIMIT + i] += dt
        acc[ACC_VARIATION + i] += abs(torque[i] - acc[ACC_PREV_TORQUE + i])
        acc[ACC_PREV_TORQUE + i] = torque[i]
    # Mechanical work of the motors, ∫ |T · ω_rel| dt with ω_rel = Bᵀ q̇.
    w1, w2, w3 = rates
    acc[ACC_ENERGY] += (abs(torque[0] * w1) + abs(torque[1] * (w2 - w1)) + abs(torque[2] * (w2 - w3))) * dt


@jit(inline=True)
def accumulate_control(acc, g_lower, needed, margin, inside):
    """Add one control update's Lemma 3 quantities (E18, :mod:`mlflc.lemma3`) to the accumulators.

    Parameters
    ----------
    acc : ndarray, shape (N_ACC,)
        The accumulators (layout :data:`ACCUMULATORS`), updated in place.
    g_lower : float
        g_ℓ, s/(kg·m²).
    needed, margin : tuple of 3 float
        Per surface, the gain |F_l|/g_ℓ needed and the margin G_l,u − |F_l|/g_ℓ, N·m.
    inside : tuple of 3 float
        Per surface, 1.0 where Γ_l is inside its boundary layer (unsaturated), else 0.0.
    """
    acc[ACC_UPDATES] += 1.0
    if g_lower < acc[ACC_G_MIN]:
        acc[ACC_G_MIN] = g_lower
    for l in range(3):
        if margin[l] > 0.0:
            acc[ACC_HOLDS + l] += 1.0
        if margin[l] < acc[ACC_MIN_MARGIN + l]:
            acc[ACC_MIN_MARGIN + l] = margin[l]
        if inside[l]:
            acc[ACC_INSIDE + l] += 1.0
        acc[ACC_HISTOGRAM + l * (GAIN_BINS + 2) + gain_bin(needed[l])] += 1.0


def performance_index(x_sq_int, t_sq_int, x_max, t_max, state_weights, torque_weights):
    """Eq. (4) with E6, for diagonal Q and R.

    Parameters
    ----------
    x_sq_int : ndarray, shape (6,)
        ∫ x_i² dt over the run, x = Y − Y_d in the paper's ordering.
    t_sq_int : ndarray, shape (3,)
        ∫ T_i² dt.
    x_max, t_max : ndarray, shapes (6,), (3,)
        Per-component maxima of |x| and |T|.
    state_weights, torque_weights : sequence of float
        Diagonals of Q (6) and R (3).

    Returns
    -------
    float
        Dimensionless (E13).

    References
    ----------
    Tu & Lee (2004), Eq. (4); ``docs/paper-notes.md`` E6, E13, E23.
    """
    # Correctly rounded sums, not BLAS's dot, whose rounding differs between CPUs (E23).
    state_den = math.fsum(np.multiply(x_max, x_max))
    torque_den = math.fsum(np.multiply(t_max, t_max))
    state = math.fsum(np.multiply(state_weights, x_sq_int)) / state_den if state_den > 0 else 0.0
    effort = math.fsum(np.multiply(torque_weights, t_sq_int)) / torque_den if torque_den > 0 else 0.0
    return state + effort


def compute(raw: dict, experiment, gains, plant) -> dict:
    """Metrics of one kernel run.

    Parameters
    ----------
    raw : dict
        From :func:`mlflc.simulation.run_kernel`: ``accumulators``, ``t_end``,
        ``n_touchdowns``, ``n_integrated``, ``wall_time``, ``hip_x`` (first, last; m).
    experiment : mlflc.config.Experiment
        Its ``metrics`` section: the weights of Eq. (4) and the absolute index's tolerances.
    gains : ndarray, shape (3,)
        G_u, N·m (the default torque tolerance of the absolute index).
    plant : ndarray
        The plant array (masses, g) for the cost of transport.

    Returns
    -------
    dict
        Name → value, in the order of :data:`METRICS`: an ndarray (3,) for a vector metric, a
        float (an int for ``steps``) for the others.
    """
    columns = compute_columns([raw], [experiment], [gains], [plant])
    return {m.name: columns[m.name][0].copy() if m.is_vector else columns[m.name][0].item() for m in METRICS}


def _sum3(values: np.ndarray) -> np.ndarray:
    """Row sums of an (n, 3) array, left to right (as :func:`numpy.sum` adds three values)."""
    return (values[:, 0] + values[:, 1]) + values[:, 2]


def compute_columns(raws, experiments, gains, plants) -> dict:
    """Metrics of several kernel runs at once: one array per metric, a row per run.

    Parameters
    ----------
    raws : sequence of dict
        From :func:`mlflc.simulation.run_kernel`, as :func:`compute` takes one.
    experiments : sequence of mlflc.config.Experiment
        Each run's experiment (its ``metrics`` section).
    gains : sequence of ndarray, shape (3,)
        Each run's G_u, N·m.
    plants : sequence of ndarray
        Each run's plant array.

    Returns
    -------
    dict of str to ndarray
        Every metric of :data:`METRICS`, in its order: shape (n, 3) for a vector metric, else (n,)
        (int64 for ``steps``). Row i equals :func:`compute` of run i, bit for bit.
    """
    acc = np.array([raw["accumulators"] for raw in raws], dtype=float).reshape(len(raws), N_ACC)
    t_end = np.array([max(raw["t_end"], 1e-300) for raw in raws])
    per_second = t_end[:, None]
    x_sq = acc[:, ACC_X_SQ : ACC_X_SQ + 6]
    t_sq = acc[:, ACC_T_SQ : ACC_T_SQ + 3]
    x_max = acc[:, ACC_X_MAX : ACC_X_MAX + 6]
    t_max = acc[:, ACC_T_MAX : ACC_T_MAX + 3]
    angle_sq, rate_sq = x_sq[:, 0:6:2], x_sq[:, 1:6:2]
    distance = np.array([float(raw["hip_x"][1] - raw["hip_x"][0]) for raw in raws])
    energy = acc[:, ACC_ENERGY]
    tolerances = [e.metrics for e in experiments]
    torque_tolerance = np.array(
        [g if t.torque_tolerance is None else t.torque_tolerance for g, t in zip(gains, tolerances)], dtype=float
    ).reshape(len(raws), 3)
    angle_tolerance_sq = np.array([np.radians(t.angle_tolerance_deg) ** 2 for t in tolerances])
    rate_tolerance_sq = np.array([np.radians(t.rate_tolerance_deg_s) ** 2 for t in tolerances])
    weight = np.array([(p[P_M1] + p[P_M2] + p[P_M3]) * p[P_G] for p in plants])
    wall = np.array([float(raw["wall_time"]) for raw in raws])
    integrated = np.array([raw["n_integrated"] for raw in raws], dtype=float)
    updates = np.maximum(acc[:, ACC_UPDATES], 1.0)[:, None]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a diverged run, no travel
        torque_term = _sum3(t_sq / torque_tolerance**2) / t_end
        angle_term = _sum3(angle_sq) / angle_tolerance_sq / t_end
        rate_term = _sum3(rate_sq) / rate_tolerance_sq / t_end
        values = {
            "performance_index": np.array(
                [
                    performance_index(xs, ts, xm, tm, t.state_weights, t.torque_weights)
                    for xs, ts, xm, tm, t in zip(x_sq, t_sq, x_max, t_max, tolerances)
                ]
            ),
            "rms_error_deg": np.degrees(np.sqrt(angle_sq / per_second)),
            "max_error_deg": np.degrees(x_max[:, 0:6:2]),
            "rise_time": acc[:, ACC_RISE10 : ACC_RISE10 + 3] - acc[:, ACC_RISE90 : ACC_RISE90 + 3],
            "steps": np.array([raw["n_touchdowns"] for raw in raws], dtype=np.int64),
            "distance": distance,
            "mean_speed": distance / t_end,
            "peak_torque": t_max.copy(),
            "energy": energy.copy(),
            "absolute_index": angle_term + rate_term + torque_term,
            "absolute_index_angle": angle_term,
            "absolute_index_rate": rate_term,
            "absolute_index_torque": torque_term,
            "cost_of_transport": np.where(distance > 0, energy / (weight * distance), np.nan),
            "rms_torque": np.sqrt(t_sq / per_second),
            "time_at_limit": acc[:, ACC_AT_LIMIT : ACC_AT_LIMIT + 3] / per_second,
            "torque_variation": acc[:, ACC_VARIATION : ACC_VARIATION + 3] / per_second,
            "lemma3_holds": acc[:, ACC_HOLDS : ACC_HOLDS + 3] / updates,
            "lemma3_min_margin": acc[:, ACC_MIN_MARGIN : ACC_MIN_MARGIN + 3].copy(),
            "lemma3_needed_gain_p95": gain_percentiles(
                acc[:, ACC_HISTOGRAM:].reshape(3 * len(raws), GAIN_BINS + 2), 0.95
            ).reshape(len(raws), 3),
            "lemma3_g_lower_min": acc[:, ACC_G_MIN].copy(),
            "boundary_layer": acc[:, ACC_INSIDE : ACC_INSIDE + 3] / updates,
            "wall_time": wall,
            "steps_per_second": np.where(wall > 0, integrated / np.where(wall > 0, wall, 1.0), np.nan),
        }
    return {m.name: values[m.name] for m in METRICS}


def json_value(value):
    """A metric value as JSON-ready data: lists for vectors, None for NaN and infinities (JSON has neither).

    Parameters
    ----------
    value : object
        A metric's value: a number (NumPy or Python), an ndarray, a list or tuple; anything else is returned as is.

    Examples
    --------
    >>> json_value(np.array([1.0, np.nan, np.inf]))
    [1.0, None, None]
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()  # nested lists, or a Python scalar for a 0-d array
    if isinstance(value, (list, tuple)):
        return [json_value(x) for x in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def as_json(metrics: dict) -> dict:
    """Metrics as JSON-ready values (NaN and infinities become null): ``json.dumps(..., allow_nan=False)`` holds.

    Parameters
    ----------
    metrics : dict
        Metric name to value (:func:`compute`).
    """
    return {k: json_value(v) for k, v in metrics.items()}
