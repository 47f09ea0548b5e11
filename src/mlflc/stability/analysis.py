"""Gait stability of one experiment: fixed point, Jacobians, multipliers, push recovery, basin slice.

:func:`analyze` finds the fixed point (:mod:`mlflc.stability.fixed_point`) and runs the
estimators of :mod:`mlflc.stability.estimators` on the biped's Poincaré map
(:class:`mlflc.stability.gait_map.GaitMap`) and returns a
:class:`StabilityResult` with every number; :mod:`mlflc.stability.store` writes it.
Garcia et al. (1998) and Westervelt et al. (2007, ch. 4) judge a gait by the eigenvalues of
its linearized stride map; this is that measurement, made on a map that is rough (E22).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..config import Experiment
from . import estimators as est
from . import spectrum
from .disturbances import BasinResult, PushResult, basin_slice, check_undisturbed, load_threshold, push_recovery
from .fixed_point import FixedPoint, Roughness, find_fixed_point
from .gait_map import GaitMap, section_normal
from .options import COMPONENTS, StabilityOptions, check_experiment
from .search import Threshold


@dataclass
class StabilityResult:
    """Everything :func:`analyze` measured (units: rad, rad/s, s unless named).

    Attributes
    ----------
    experiment : mlflc.config.Experiment
        The experiment analysed.
    options : StabilityOptions
        The analysis options.
    fixed_point : fixed_point.FixedPoint
    roughness : fixed_point.Roughness
        Of the map at x*.
    unit : ndarray (6,)
        The perturbation unit of each component (the roughness, or a small step for a smooth map).
    scatter : ndarray (6,)
        The walk's own scatter about x*: the standard deviation of the settled post-exchange
        states of continuous walks (at least ``unit``). Larger than the roughness of P where
        the phase of the zero-order hold at a step's start matters (E22).
    fd, fit : estimators.JacobianEstimate
        Finite differences and least squares.
    multipliers_fd, multipliers_fit : spectrum.Multipliers
    spread : dict
        ``max_modulus`` (|difference of the two largest moduli|), ``eigenvalues`` (largest
        distance of the paired section multipliers), ``matrix`` (‖J_fd − J_fit‖_F / ‖J_fit‖_F, scaled).
    verdict : str
        ``orbitally stable``, ``unstable``, ``undecided`` or ``undetermined`` (see :func:`verdict`).
    decay : spectrum.DecayCheck
    normal : ndarray (6,)
        Gradient of the section's defining function at x*.
    push : PushResult or None
    payload, touchdown_force : Threshold or None
    basin : BasinResult or None
    runs : int
        Kernel runs the analysis made.
    elapsed : float
        Its wall time, s.
    executor : str
        Where the runs ran.
    """

    experiment: Experiment
    options: StabilityOptions
    fixed_point: FixedPoint
    roughness: Roughness
    unit: np.ndarray
    scatter: np.ndarray
    fd: est.JacobianEstimate
    fit: est.JacobianEstimate
    multipliers_fd: spectrum.Multipliers
    multipliers_fit: spectrum.Multipliers
    spread: dict
    verdict: str
    decay: spectrum.DecayCheck
    normal: np.ndarray
    push: PushResult | None = None
    payload: Threshold | None = None
    touchdown_force: Threshold | None = None
    basin: BasinResult | None = None
    runs: int = 0
    elapsed: float = 0.0
    executor: str = "this process"

    @property
    def max_modulus(self) -> float:
        """Largest multiplier modulus on the section, least squares (the headline number)."""
        return self.multipliers_fit.max_modulus

    def claim(self) -> str:
        """One sentence for a report, e.g. ``fig09_small_error: orbitally stable, max |λ| 0.12 (95 % …``."""
        return (
            f"{self.experiment.name}: {self.verdict}, max |λ| {self.multipliers_fit.describe()} by least squares "
            f"over {self.fit.runs} starts, {self.multipliers_fd.describe()} by finite differences"
        )

    def summary_text(self, path=None) -> str:
        """The numbers for a terminal: what was measured, in a few lines.

        Parameters
        ----------
        path : str or pathlib.Path, optional
            The stability file, named on the first line.

        Returns
        -------
        str
            The lines, joined.
        """
        fp, fit, fd = self.fixed_point, self.multipliers_fit, self.multipliers_fd
        how = f"mean of {fp.samples} settled steps" if fp.method == "mean" else f"Newton, {fp.samples} iterations"
        lines = [
            f"{self.experiment.name}: {self.verdict}" + (f"   ({path})" if path else ""),
            f"  fixed point x*      {vector_text(fp.x)} rad, rad/s ({how})",
            f"  unit (roughness)    {vector_text(self.unit)} rad, rad/s",
            f"  walk's own scatter  {vector_text(self.scatter)} rad, rad/s",
        ]
        for label, m, e in (("least squares", fit, self.fit), ("finite diff.", fd, self.fd)):
            lines.append(
                f"  {label:<18}  max |λ| {m.describe()}  "
                f"λ = {', '.join(complex_text(v) for v in m.values[:-1])}  "
                f"(section normal {complex_text(m.values[-1])})"
            )
            extra = f", R² {e.explained:.2f}" if np.isfinite(e.explained) else ""
            lines.append(
                f"  {'':<18}  {e.runs} runs, residual {vector_text(e.residual, 2)} unit{extra}, "
                f"sub-ensembles' spread {e.excess_spread:.2f} x their scatter's"
            )
        s = self.spread
        lines.append(
            f"  spread              |Δ max|λ|| {s['max_modulus']:.3f}, paired multipliers {s['eigenvalues']:.3f}, "
            f"matrices {s['matrix']:.2f}"
        )
        d = self.decay
        lines.append(
            f"  decay, k = 1…{d.steps[-1]}      predicted {vector_text(d.predicted)} "
            f"± {vector_text(d.predicted_sd, 3)}; "
            f"observed {vector_text(d.observed)} ± {vector_text(d.observed_sd, 3)} (RMS gain, {d.members} walks; "
            f"z {vector_text(d.z, 2)})"
        )
        if self.push is not None:
            p = self.push.options
            lines.append(f"  push (step {p.step}, phase {p.phase:g}, {p.duration:g} s)")
            lines.append(f"    forward           {threshold_text(self.push.forward, 'N·s')}")
            lines.append(f"    backward          {threshold_text(self.push.backward, 'N·s')}")
        for label, t in (("largest payload", self.payload), ("touchdown force", self.touchdown_force)):
            if t is not None:
                lines.append(f"  {label:<18}  {threshold_text(t, 'kg')}")
        if self.basin is not None:
            b, counts = self.basin.options, self.basin.counts()
            lines.append(
                f"  basin {b.x.component} x {b.y.component}: {counts['converges']} converge, "
                f"{counts['off_cycle']} walk off the cycle, {counts['falls']} fall ({b.steps} steps each)"
            )
        lines.append(f"  {self.runs} walks in {self.elapsed:.1f} s on {self.executor}")
        return "\n".join(lines)

    def as_json(self) -> dict:
        """The numbers as plain JSON types (complex numbers as [re, im])."""

        def complex_list(values):
            return [[float(np.real(v)), float(np.imag(v))] for v in values]

        def threshold(t: Threshold | None):
            if t is None:
                return None
            return {
                "survived": t.survived,
                "failed": t.failed if t.bounded else None,
                "tolerance": t.tolerance,
                "evaluations": t.evaluations,
                "non_monotone": t.non_monotone,
            }

        def multiplier_json(m: spectrum.Multipliers):
            return {
                "values": complex_list(m.values),
                "modulus": [float(abs(v)) for v in m.values],
                "max_modulus": m.max_modulus,
                "interval": list(m.interval),
                "section_normal": None if m.section_normal is None else complex_list([m.section_normal])[0],
                "largest_gain": m.largest_gain,
                "determined": m.determined,
                "undetermined": m.undetermined,
            }

        out = {
            "name": self.experiment.name,
            "verdict": self.verdict,
            "claim": self.claim(),
            "fixed_point": {
                "x": self.fixed_point.x.tolist(),
                "standard_error": self.fixed_point.standard_error.tolist(),
                "method": self.fixed_point.method,
                "reason": self.fixed_point.reason,
                "samples": self.fixed_point.samples,
            },
            "components": list(COMPONENTS),
            "unit": self.unit.tolist(),
            "scatter": self.scatter.tolist(),
            "smooth": self.roughness.smooth,
            "finite_differences": {
                **multiplier_json(self.multipliers_fd),
                "runs": self.fd.runs,
                "failed": self.fd.failed,
                "step": self.fd.step.tolist(),
                "residual": self.fd.residual.tolist(),
                "excess_spread": self.fd.excess_spread,
            },
            "least_squares": {
                **multiplier_json(self.multipliers_fit),
                "runs": self.fit.runs,
                "failed": self.fit.failed,
                "residual": self.fit.residual.tolist(),
                "explained": self.fit.explained,
                "intercept": self.fit.intercept.tolist(),
                "excess_spread": self.fit.excess_spread,
            },
            "spread": self.spread,
            "decay": {
                "steps": self.decay.steps.tolist(),
                "predicted": self.decay.predicted.tolist(),
                "predicted_sd": self.decay.predicted_sd.tolist(),
                "observed": self.decay.observed.tolist(),
                "observed_sd": self.decay.observed_sd.tolist(),
                "modulus_power": self.decay.modulus_power.tolist(),
                "z": self.decay.z.tolist(),
                "members": self.decay.members,
            },
            "push": None,
            "payload_kg": threshold(self.payload),
            "touchdown_force_kg": threshold(self.touchdown_force),
            "basin": None,
            "runs": self.runs,
            "elapsed_s": round(self.elapsed, 3),
            "executor": self.executor,
        }
        if self.push is not None:
            out["push"] = {
                "step": self.push.options.step,
                "phase": self.push.options.phase,
                "duration_s": self.push.options.duration,
                "start_time_s": self.push.start_time,
                "step_duration_s": self.push.step_duration,
                "forward_Ns": threshold(self.push.forward),
                "backward_Ns": threshold(self.push.backward),
            }
        if self.basin is not None:
            b = self.basin.options
            out["basin"] = {
                "x": [b.x.component, b.x.low, b.x.high, b.x.count],
                "y": [b.y.component, b.y.low, b.y.high, b.y.count],
                "steps": b.steps,
                "counts": self.basin.counts(),
            }
        return out


def vector_text(values, digits: int = 4) -> str:
    """A vector as ``[a, b, …]`` with ``digits`` significant digits, ``—`` for a non-finite entry.

    Parameters
    ----------
    values : sequence of float
        The vector.
    digits : int, optional
        Significant digits.

    Returns
    -------
    str
        The text.
    """
    return "[" + ", ".join("—" if not np.isfinite(v) else f"{v:.{digits}g}" for v in values) + "]"


def complex_text(value) -> str:
    """A multiplier as ``re±imi`` to three decimals (``re`` alone when it is real).

    Parameters
    ----------
    value : complex
        A multiplier.

    Returns
    -------
    str
        The text, ``i`` for the imaginary unit.
    """
    re, im = float(np.real(value)), float(np.imag(value))
    return f"{re:.3f}" if abs(im) < 5e-4 else f"{re:.3f}{'+' if im >= 0 else '−'}{abs(im):.3f}i"


def threshold_text(t: Threshold, unit: str) -> str:
    """A disturbance threshold with its bracket, tolerance and the larger values that survived.

    Parameters
    ----------
    t : Threshold
        A search's result.
    unit : str
        The disturbance's unit (N·s, kg).

    Returns
    -------
    str
        One line.
    """
    if not t.bounded:
        return f"≥ {t.survived:g} {unit} (nothing up to the cap failed)"
    odd = f", {t.non_monotone} larger survived" if t.non_monotone else ""
    return f"{t.survived:.3g} {unit} (fails at {t.failed:.3g}, tolerance {t.tolerance:g}{odd})"


def verdict(fd: spectrum.Multipliers, fit: spectrum.Multipliers) -> str:
    """The verdict on the largest multiplier modulus of both estimates.

    ``undetermined`` if either estimate is (the map is too rough at the probed scale for a
    linearisation to mean something; :func:`spectrum.multipliers` says why), else
    ``orbitally stable`` if both intervals lie below 1, ``unstable`` if both lie above,
    ``undecided`` otherwise.

    Parameters
    ----------
    fd : spectrum.Multipliers
        The finite differences' multipliers.
    fit : spectrum.Multipliers
        The least squares' multipliers.

    Returns
    -------
    str
        One of the four verdicts.

    References
    ----------
    docs/paper-notes.md E22.
    """
    if not (fd.determined and fit.determined):
        return "undetermined"
    if max(fd.interval[1], fit.interval[1]) < 1:
        return "orbitally stable"
    if min(fd.interval[0], fit.interval[0]) > 1:
        return "unstable"
    return "undecided"


def analyze(experiment, options: StabilityOptions | None = None, executor=None, progress=None, source: str = ""):
    """Measure the stability of an experiment's periodic gait.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        One gait segment, no push or torque pulse (:func:`check_experiment`).
    options : StabilityOptions, optional
    executor : optional
        From :func:`mlflc.batch.make_executor`; None runs every walk in this process.
    progress : callable, optional
        Called with a short text as each stage starts.
    source : str
        Names the experiment in error messages (its file).

    Returns
    -------
    StabilityResult

    Raises
    ------
    StabilityError
        Invalid options or an experiment without one periodic gait.
    fixed_point.MapFailure
        The walk falls before it settles (no gait to analyse), or everything perturbed fell.
    """
    started = time.perf_counter()
    options = (options or StabilityOptions()).check()
    check_experiment(experiment, source or experiment.name)
    say = progress or (lambda text: None)
    rng = np.random.default_rng(options.seed)
    gait = GaitMap(experiment, executor)

    say("fixed point")
    fixed = find_fixed_point(gait.step, gait.start, rng, walk=gait.walk)
    x = fixed.x
    jacobians = est.jacobians(gait.step, fixed, rng, options.members, options.fd_scale, options.fit_scale, say)
    unit, dither, fd, fit = jacobians.unit, jacobians.dither, jacobians.fd, jacobians.fit
    scatter = np.maximum(fixed.settled_spread, unit)
    normal = section_normal(x, gait.plant)
    m_fd, m_fit = spectrum.multipliers(fd, unit, normal), spectrum.multipliers(fit, unit, normal)
    on_section = len(COMPONENTS) - 1
    spread = {
        "max_modulus": abs(m_fd.max_modulus - m_fit.max_modulus),
        "eigenvalues": spectrum.eigenvalue_spread(m_fd, m_fit, on_section),
        "matrix": float(np.linalg.norm(fd.scaled - fit.scaled) / np.linalg.norm(fit.scaled)),
    }
    say(f"decay check ({options.members} walks of {options.decay_steps} steps)")
    decay = spectrum.decay_check(
        gait.walk, x, unit, fit, m_fit.max_modulus, rng, options.members, options.decay_steps, dither
    )
    result = StabilityResult(
        experiment=experiment,
        options=options,
        fixed_point=fixed,
        roughness=jacobians.roughness,
        unit=unit,
        scatter=scatter,
        fd=fd,
        fit=fit,
        multipliers_fd=m_fd,
        multipliers_fit=m_fit,
        spread=spread,
        verdict=verdict(m_fd, m_fit),
        decay=decay,
        normal=normal,
    )
    if options.push is not None or options.payload or options.touchdown_force:
        check_undisturbed(gait, x, options, rng, dither)
    if options.push is not None:
        say("push recovery")
        result.push = push_recovery(gait, x, options.push, options, rng, dither)
    if options.payload:
        say("largest payload")
        result.payload = load_threshold(gait, x, options, "payload", rng, dither)
    if options.touchdown_force:
        say("largest touchdown force")
        result.touchdown_force = load_threshold(gait, x, options, "touchdown_force", rng, dither)
    if options.basin is not None:
        b = options.basin
        say(f"basin slice ({b.x.count} x {b.y.count} starts, {b.steps} steps each)")
        result.basin = basin_slice(gait, x, scatter, b)
    result.runs = gait.runs
    result.elapsed = time.perf_counter() - started
    result.executor = getattr(executor, "label", "this process")
    return result
