"""Run metrics: the performance index of Eq. (4), tracking errors, rise time, gait and effort.

All of them come from accumulators the kernel updates at every integration step, so the
stored series' thinning (``simulation.record_every``) never changes them.

============================  =====  ==========================================================
name                          unit   definition
============================  =====  ==========================================================
``performance_index``         —      Eq. (4) with E6: ∫xᵀQx dt / (|x|maxᵀ|x|max)
                                     + ∫TᵀRT dt / (|T|maxᵀ|T|max), x = Y − Y_d, |·|max
                                     per-component maxima over the run
``rms_error_deg``             deg    (3,) time-RMS of θi − θi*
``max_error_deg``             deg    (3,) max |θi − θi*|
``rise_time``                 s      (3,) E7: |error| from 90 % to 10 % of its initial value
                                     (NaN when a joint starts on the reference or never gets there)
``steps``                     —      support exchanges
``distance``                  m      hip displacement along x
``mean_speed``                m/s    distance / simulated time
``peak_torque``               N·m    (3,) max |T| per motor [ankle, hip–torso, hip–swing]
``energy``                    J      ∫ |T · ω_rel| dt, ω_rel = Bᵀ q̇ (the joints' relative rates)
``wall_time``                 s      kernel time
``steps_per_second``          1/s    RK4 steps per second of wall time
============================  =====  ==========================================================
"""

from __future__ import annotations

import numpy as np

from .simulation import ACC_ENERGY, ACC_RISE10, ACC_RISE90

#: Metric names in the order they are printed; vector metrics have one value per joint.
SCALAR_METRICS = ("performance_index", "steps", "distance", "mean_speed", "energy", "wall_time",
                  "steps_per_second")
VECTOR_METRICS = ("rms_error_deg", "max_error_deg", "rise_time", "peak_torque")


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


def compute(raw, experiment, hip) -> dict:
    """Metrics of one kernel run (``raw`` from :func:`mlflc.simulation.run_arrays`)."""
    acc = raw["accumulators"]
    t_end = max(raw["t_end"], 1e-300)
    angle = slice(0, 6, 2)
    distance = float(hip[-1, 0] - hip[0, 0])
    scalars = acc["acc"]
    return {
        "performance_index": performance_index(
            acc["x_sq_int"], acc["t_sq_int"], acc["x_max"], acc["t_max"],
            experiment.metrics.state_weights, experiment.metrics.torque_weights),
        "rms_error_deg": np.degrees(np.sqrt(acc["x_sq_int"][angle] / t_end)),
        "max_error_deg": np.degrees(acc["x_max"][angle]),
        "rise_time": scalars[ACC_RISE10:ACC_RISE10 + 3] - scalars[ACC_RISE90:ACC_RISE90 + 3],
        "steps": int(raw["n_touchdowns"]),
        "distance": distance,
        "mean_speed": distance / t_end,
        "peak_torque": acc["t_max"].copy(),
        "energy": float(scalars[ACC_ENERGY]),
        "wall_time": float(raw["wall_time"]),
        "steps_per_second": raw["n_integrated"] / raw["wall_time"] if raw["wall_time"] > 0 else float("nan"),
    }


def as_json(metrics: dict) -> dict:
    """Metrics as JSON-ready values (NaN becomes null)."""
    def clean(v):
        if isinstance(v, np.ndarray):
            return [clean(x) for x in v.tolist()]
        if isinstance(v, (float, np.floating)):
            return None if not np.isfinite(v) else float(v)
        if isinstance(v, (np.integer,)):
            return int(v)
        return v
    return {k: clean(v) for k, v in metrics.items()}
