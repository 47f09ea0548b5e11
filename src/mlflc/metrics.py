"""Run metrics: one registry of every metric, the kernel's accumulators, and their evaluation.

Every metric comes from accumulators the kernel updates at every integration step
(:func:`accumulate`), so the stored series' thinning (``simulation.record_every``) never
changes them. :data:`METRICS` is the one definition of each metric's name, unit, shape and
which direction is better; the run file, the sweep file, the CLI and the plots read it.

============================  =====  ==========================================================
name                          unit   definition
============================  =====  ==========================================================
``performance_index``         1      Eq. (4) with E6: ∫xᵀQx dt / (|x|maxᵀ|x|max)
                                     + ∫TᵀRT dt / (|T|maxᵀ|T|max), x = Y − Y_d, |·|max
                                     per-component maxima over the run (scale-free, E13)
``rms_error_deg``             deg    (3,) time-RMS of θi − θi*
``max_error_deg``             deg    (3,) max |θi − θi*|
``rise_time``                 s      (3,) E7: |error| from 90 % to 10 % of its initial value
                                     (NaN when a joint starts on the reference or never gets there)
``steps``                     1      support exchanges
``distance``                  m      hip displacement along x
``mean_speed``                m/s    distance / simulated time
``peak_torque``               N·m    (3,) max |T| per motor [ankle, hip–torso, hip–swing]
``energy``                    J      ∫ |T · ω_rel| dt, ω_rel = Bᵀ q̇ (the joints' relative rates)
``wall_time``                 s      kernel time
``steps_per_second``          1/s    RK4 steps per second of wall time
============================  =====  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit


@dataclass(frozen=True)
class Metric:
    """One metric of a run.

    Attributes
    ----------
    name : str
    unit : str
        UDUNITS-style text (``1`` for dimensionless).
    shape : {"scalar", "link", "motor"}
        A number, or one value per link (stance, torso, swing) or per motor.
    better : {"lower", "higher", None}
        Which direction ranks a design better; None for descriptive metrics.
    description : str
    """

    name: str
    unit: str
    shape: str
    better: str | None
    description: str

    @property
    def is_vector(self) -> bool:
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
    Metric("wall_time", "s", "scalar", "lower", "wall time of the compiled kernel"),
    Metric("steps_per_second", "1/s", "scalar", "higher", "RK4 steps per second of kernel wall time"),
)
BY_NAME = {m.name: m for m in METRICS}
#: Metrics that measure the machine, not the design (excluded from exact comparisons).
TIMING_METRICS = ("wall_time", "steps_per_second")

# Layout of the accumulator vector the kernel updates (one float array).
ACC_X_SQ = 0  # ∫ x_i² dt, (6,) in the paper's ordering of Y
ACC_T_SQ = 6  # ∫ T_i² dt, (3,)
ACC_X_MAX = 9  # max |x_i|, (6,)
ACC_T_MAX = 15  # max |T_i|, (3,)
ACC_ENERGY = 18  # ∫ |T · ω_rel| dt
ACC_RISE90 = 19  # time |error_i| first reached 90 % of its initial value, (3,)
ACC_RISE10 = 22  # ... 10 %, (3,)
ACC_E0 = 25  # initial |error_i|, (3,)
ACC_PREV_ABS = 28  # |error_i| at the previous step, (3,)
N_ACC = 31


def new_accumulators() -> np.ndarray:
    """A fresh accumulator vector (zeros; :func:`start_accumulators` sets the rise-time slots)."""
    return np.zeros(N_ACC)


@jit(inline=True)
def start_accumulators(acc, angle_errors):
    """Record the initial |error| of each joint (E7) and mark the rise-time crossings as not yet seen."""
    for i in range(3):
        e0 = abs(angle_errors[i])
        acc[ACC_E0 + i] = e0
        acc[ACC_PREV_ABS + i] = e0
        acc[ACC_RISE90 + i] = np.nan
        acc[ACC_RISE10 + i] = np.nan


@jit(inline=True)
def _first_crossing(acc, slot, level, before, after, t, dt):
    """Record (once) the time |error| first falls to ``level``, interpolated within the step."""
    if np.isnan(acc[slot]) and after <= level:
        w = (before - level) / (before - after) if before != after else 1.0
        acc[slot] = t - dt + w * dt


@jit(inline=True)
def accumulate(acc, error, torque, rates, t, dt):
    """Add one integration step to the accumulators.

    Parameters
    ----------
    acc : ndarray, shape (N_ACC,)
    error : tuple of 6 float
        x = Y − Y_d at the end of the step, paper's ordering (rad, rad/s).
    torque : tuple of 3 float
        Motor torques held over the step, N·m.
    rates : tuple of 3 float
        θ̇1, θ̇2, θ̇3 at the end of the step, rad/s.
    t, dt : float
        Time at the end of the step and its length, s.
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
    # Mechanical work of the motors, ∫ |T · ω_rel| dt with ω_rel = Bᵀ q̇.
    w1, w2, w3 = rates
    acc[ACC_ENERGY] += (abs(torque[0] * w1) + abs(torque[1] * (w2 - w1)) + abs(torque[2] * (w2 - w3))) * dt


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
    """
    state_den = float(x_max @ x_max)
    torque_den = float(t_max @ t_max)
    state = float(np.dot(state_weights, x_sq_int)) / state_den if state_den > 0 else 0.0
    effort = float(np.dot(torque_weights, t_sq_int)) / torque_den if torque_den > 0 else 0.0
    return state + effort


def compute(raw: dict, experiment) -> dict:
    """Metrics of one kernel run.

    Parameters
    ----------
    raw : dict
        From :func:`mlflc.simulation.run_experiment`: ``accumulators``, ``t_end``,
        ``n_touchdowns``, ``n_integrated``, ``wall_time``, ``hip_x`` (first, last; m).
    experiment : mlflc.config.Experiment

    Returns
    -------
    dict
        Name → value, in the order of :data:`METRICS`.
    """
    acc = raw["accumulators"]
    t_end = max(raw["t_end"], 1e-300)
    angle = slice(0, 6, 2)
    x_sq = acc[ACC_X_SQ : ACC_X_SQ + 6]
    t_sq = acc[ACC_T_SQ : ACC_T_SQ + 3]
    x_max = acc[ACC_X_MAX : ACC_X_MAX + 6]
    t_max = acc[ACC_T_MAX : ACC_T_MAX + 3]
    distance = float(raw["hip_x"][1] - raw["hip_x"][0])
    values = {
        "performance_index": performance_index(
            x_sq, t_sq, x_max, t_max, experiment.metrics.state_weights, experiment.metrics.torque_weights
        ),
        "rms_error_deg": np.degrees(np.sqrt(x_sq[angle] / t_end)),
        "max_error_deg": np.degrees(x_max[angle]),
        "rise_time": acc[ACC_RISE10 : ACC_RISE10 + 3] - acc[ACC_RISE90 : ACC_RISE90 + 3],
        "steps": int(raw["n_touchdowns"]),
        "distance": distance,
        "mean_speed": distance / t_end,
        "peak_torque": t_max.copy(),
        "energy": float(acc[ACC_ENERGY]),
        "wall_time": float(raw["wall_time"]),
        "steps_per_second": raw["n_integrated"] / raw["wall_time"] if raw["wall_time"] > 0 else float("nan"),
    }
    return {m.name: values[m.name] for m in METRICS}


def json_value(value):
    """A metric value as JSON-ready data: lists for vectors, None for NaN and infinities (JSON has neither)."""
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
    """Metrics as JSON-ready values (NaN and infinities become null): ``json.dumps(..., allow_nan=False)`` holds."""
    return {k: json_value(v) for k, v in metrics.items()}
