"""The stability file: one HDF5 (netCDF-4) file per analysis, never overwritten.

``<out>/<name>-stability-<UTC time>-<hash>.h5`` (the hash is of the resolved experiment and
the options), written under a temporary name and renamed when complete
(:func:`mlflc.storage.atomic_write`). Every variable has a dimension scale on each axis,
``units`` and ``long_name``, so ``xarray.open_dataset(path, engine="h5netcdf")`` reads it::

    /                          attrs: kind = "mlflc-stability", format_version, Conventions,
                               title, mlflc_version, created_utc, config_yaml, config_sha256,
                               options (JSON), verdict, claim, fixed_point_method,
                               fixed_point_reason, executor, runs, elapsed_s
    /state /state_from         the six components: output (row) and input (column) of a Jacobian
    /multiplier                0 … 5, by decreasing modulus; 5 is the section-normal one
    /fixed_point (state)       rad, rad/s; with its standard error, the unit, the scatter, the roughness
    /jacobian_fd /jacobian_fit (state, state_from): in the map's units; *_scaled in units of /unit
    /multipliers_{fd,fit}_{re,im,modulus} (multiplier)
    /max_modulus_{fd,fit}{,_low,_high}, /largest_gain_*, /spread_*, /{fd,fit}_excess_spread  scalars;
                               max_modulus_* attrs: undetermined (why, or empty)
    /decay_step, /decay_{predicted,observed}{,_sd}, /decay_modulus_power
    /direction (forward, backward), /push_survived /push_failed (direction) N*s   (with --push)
    /payload_survived ... kg, /touchdown_force_survived ... kg                     (if asked)
    /basin_x /basin_y          offsets of two components, deg or deg/s             (with --basin)
    /basin_outcome (basin_y, basin_x) int8: 0 converges, 1 off_cycle, 2 falls; /basin_distance
"""

from __future__ import annotations

import glob
import hashlib
import io
import json
from pathlib import Path

import numpy as np

from .. import __version__
from ..provenance import git_commit, package_versions
from ..storage import PARTIAL_SUFFIX, atomic_write, file_kind, utc_stamp
from ..stored import StoredFile
from .analysis import StabilityResult
from .disturbances import CONVERGED_STEPS, CONVERGENCE_TOLERANCE, OUTCOMES, BasinResult
from .options import COMPONENTS, StabilityError, component_offset_key

#: Root attribute ``kind`` of a stability file.
KIND = "mlflc-stability"
FORMAT_VERSION = 1
_COMPRESSION = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
_STATE_UNITS = "rad, rad/s"
_JACOBIAN_UNITS = "row unit per column unit (rad, rad/s)"


def output_path(out_dir, experiment, options, moment) -> Path:
    """A path in ``out_dir`` that does not exist yet: ``<name>-stability-<UTC>-<hash>[-k].h5``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The output folder.
    experiment : mlflc.config.Experiment
        The analysed experiment: its name starts the file's, and its YAML goes into the hash.
    options : mlflc.stability.options.StabilityOptions
        The analysis options, also hashed.
    moment : datetime.datetime
        When the analysis started, UTC.

    Returns
    -------
    pathlib.Path
        The first free name, ``-k`` counting up from 2.

    Raises
    ------
    StabilityError
        When no free name is left.
    """
    digest = hashlib.sha256((experiment.to_yaml() + json.dumps(options.as_dict(), sort_keys=True)).encode())
    base = f"{experiment.name}-stability-{utc_stamp(moment)}-{digest.hexdigest()[:8]}"
    out_dir = Path(out_dir)
    for k in range(1, 10_000):
        path = out_dir / (f"{base}.h5" if k == 1 else f"{base}-{k}.h5")
        if not path.exists() and not _being_written(path):
            return path
    raise StabilityError(f"{out_dir}: no free file name for {base}.h5")


def _being_written(path: Path) -> bool:
    """Whether a temporary file of ``path`` exists (:func:`mlflc.storage.atomic_write` names them)."""
    return any(path.parent.glob(f"{glob.escape(path.name)}*{PARTIAL_SUFFIX}"))


class _Writer:
    """Variables into an open h5py file, each with dimension scales, units and long_name."""

    def __init__(self, f):
        self.f = f

    def coordinate(self, name, values, units: str, long_name: str, **attrs):
        import h5py

        data = np.asarray(values)
        if data.dtype.kind in "US":
            ds = self.f.create_dataset(name, data=np.array(values, dtype=object), dtype=h5py.string_dtype())
        else:
            ds = self.f.create_dataset(name, data=data)
        ds.make_scale(name)
        ds.attrs.update({"units": units, "long_name": long_name, **attrs})

    def variable(self, name, data, dims: tuple, units: str, long_name: str, **attrs):
        data = np.asarray(data)
        ds = self.f.create_dataset(name, data=data, **(_COMPRESSION if data.ndim else {}))
        for axis, dim in enumerate(dims):
            ds.dims[axis].attach_scale(self.f[dim])
        ds.attrs.update({"units": units, "long_name": long_name, **attrs})


def write_stability(result: StabilityResult, path, created) -> Path:
    """Write ``result`` to ``path`` (a name from :func:`output_path`) atomically; returns the path.

    Parameters
    ----------
    result : StabilityResult
        The analysis.
    path : str or pathlib.Path
        Where it goes.
    created : datetime.datetime
        When the analysis started, UTC, stored as the file's creation time.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    FileExistsError
        ``path`` exists (another process took the name since it was chosen): a stability file
        is never replaced, and nothing is written.
    """
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Built in memory, then written in one go: a full disk fails that write with ENOSPC, where
    # HDF5's own failed writes surface only as errors h5py prints while it frees its objects.
    image = io.BytesIO()
    with h5py.File(image, "w") as f:
        _write(_Writer(f), result, created)
    with atomic_write(path, replace=False) as tmp:
        Path(tmp).write_bytes(image.getbuffer())
    return path


def _write(w: _Writer, r: StabilityResult, created) -> None:
    experiment = r.experiment
    w.f.attrs.update(
        {
            "kind": KIND,
            "format_version": FORMAT_VERSION,
            "Conventions": "CF-1.8",
            "title": f"mlflc gait stability of {experiment.name}",
            "mlflc_version": __version__,
            "versions": json.dumps(package_versions()),
            "git_commit": git_commit() or "",
            "created_utc": created.isoformat(),
            "config_yaml": experiment.to_yaml(),
            "config_sha256": experiment.sha256(),
            "options": json.dumps(r.options.as_dict()),
            "verdict": r.verdict,
            "claim": r.claim(),
            "fixed_point_method": r.fixed_point.method,
            "fixed_point_reason": r.fixed_point.reason,
            "executor": r.executor,
            "runs": r.runs,
            "elapsed_s": r.elapsed,
        }
    )
    w.coordinate("state", COMPONENTS, "1", "state component (Jacobian row: after the step)")
    w.coordinate("state_from", COMPONENTS, "1", "state component (Jacobian column: before the step)")
    w.coordinate(
        "multiplier",
        np.arange(len(COMPONENTS)),
        "1",
        "multiplier, by decreasing modulus; the last is the section-normal one",
    )
    fp = r.fixed_point
    w.variable("fixed_point", fp.x, ("state",), _STATE_UNITS, "fixed point x* of the Poincare map", method=fp.method)
    w.variable("fixed_point_standard_error", fp.standard_error, ("state",), _STATE_UNITS, "standard error of x*")
    w.variable("unit", r.unit, ("state",), _STATE_UNITS, "perturbation unit: the map's roughness at x*")
    w.variable("scatter", r.scatter, ("state",), _STATE_UNITS, "the walk's own scatter: std of settled states")
    w.variable("roughness", r.roughness.spread, ("state",), _STATE_UNITS, "spread of P(x* + 1e-9 dither)")
    w.variable("mean_step", r.roughness.mean_step, ("state",), _STATE_UNITS, "mean of P(x* + 1e-9 dither) - x*")
    w.variable("section_normal", r.normal, ("state",), "m", "gradient of the touchdown surface at x*")
    for label, estimate, m in (("fd", r.fd, r.multipliers_fd), ("fit", r.fit, r.multipliers_fit)):
        words = "finite differences" if label == "fd" else "least squares"
        w.variable(f"jacobian_{label}", estimate.matrix, ("state", "state_from"), _JACOBIAN_UNITS, f"Jacobian, {words}")
        w.variable(
            f"jacobian_{label}_scaled",
            estimate.scaled,
            ("state", "state_from"),
            "1",
            f"Jacobian in units of /unit, {words}",
        )
        w.variable(f"{label}_step", estimate.step, ("state_from",), _STATE_UNITS, f"perturbation size, {words}")
        w.variable(
            f"{label}_residual", estimate.residual, ("state",), "1", f"RMS scatter about the linear map, {words}"
        )
        w.variable(f"multipliers_{label}_re", np.real(m.values), ("multiplier",), "1", f"multipliers (real), {words}")
        w.variable(f"multipliers_{label}_im", np.imag(m.values), ("multiplier",), "1", f"multipliers (imag), {words}")
        w.variable(f"multipliers_{label}_modulus", np.abs(m.values), ("multiplier",), "1", f"|multiplier|, {words}")
        w.variable(
            f"max_modulus_{label}",
            m.max_modulus,
            (),
            "1",
            f"largest |multiplier| on the section, {words}",
            undetermined=m.undetermined,  # empty when determined; else why not
        )
        interval = "95 % jackknife interval over sub-ensembles"
        w.variable(f"max_modulus_{label}_low", m.interval[0], (), "1", f"{interval}, low, {words}")
        w.variable(f"max_modulus_{label}_high", m.interval[1], (), "1", f"{interval}, high, {words}")
        w.variable(
            f"{label}_excess_spread",
            estimate.excess_spread,
            (),
            "1",
            f"variance across sub-ensembles over that of the runs' scatter, {words}",
        )
        w.variable(f"largest_gain_{label}", m.largest_gain, (), "1", f"largest singular value, scaled, {words}")
        w.variable(f"{label}_runs", estimate.runs, (), "1", f"map evaluations, {words}")
    w.variable("fit_intercept", r.fit.intercept, ("state",), "1", "least-squares constant term, in units of /unit")
    w.variable("fit_explained", r.fit.explained, (), "1", "fraction of the variance the least-squares fit explains")
    w.variable("spread_max_modulus", r.spread["max_modulus"], (), "1", "|max modulus fd - max modulus fit|")
    w.variable("spread_eigenvalues", r.spread["eigenvalues"], (), "1", "largest distance of paired section multipliers")
    w.variable("spread_matrix", r.spread["matrix"], (), "1", "|J_fd - J_fit|_F / |J_fit|_F, scaled")
    d = r.decay
    w.coordinate("decay_step", d.steps, "1", "steps after the perturbed start")
    for name, values, words in (
        ("decay_predicted", d.predicted, "RMS gain of A^k (least squares)"),
        ("decay_predicted_sd", d.predicted_sd, "bootstrap standard deviation of the predicted gain"),
        ("decay_observed", d.observed, "RMS gain of the observed k-step response"),
        ("decay_observed_sd", d.observed_sd, "bootstrap standard deviation of the observed gain"),
        ("decay_modulus_power", d.modulus_power, "largest |multiplier| to the power k"),
    ):
        w.variable(name, values, ("decay_step",), "1", words, members=d.members)
    if r.push is not None:
        p = r.push
        w.coordinate("direction", ("forward", "backward"), "1", "direction of the push (+x forward)")
        attrs = {
            "step": p.options.step,
            "phase": p.options.phase,
            "duration_s": p.options.duration,
            "start_time_s": p.start_time,
            "step_duration_s": p.step_duration,
            "tolerance": p.options.tolerance,
        }
        both = (p.forward, p.backward)
        w.variable(
            "push_survived", [t.survived for t in both], ("direction",), "N*s", "largest impulse survived", **attrs
        )
        w.variable(
            "push_failed", [t.failed for t in both], ("direction",), "N*s", "smallest impulse that failed", **attrs
        )
        w.variable(
            "push_non_monotone", [t.non_monotone for t in both], ("direction",), "1", "impulses above it survived"
        )
    for name, t in (("payload", r.payload), ("touchdown_force", r.touchdown_force)):
        if t is not None:
            words = "extra torso payload" if name == "payload" else "extra touchdown force (mass * g)"
            attrs = {"tolerance": t.tolerance, "non_monotone": t.non_monotone}
            w.variable(f"{name}_survived", t.survived, (), "kg", f"largest {words} survived", **attrs)
            w.variable(f"{name}_failed", t.failed, (), "kg", f"smallest {words} that failed", **attrs)
    if r.basin is not None:
        _write_basin(w, r.basin)


def _write_basin(w: _Writer, b: BasinResult) -> None:
    for dim, axis in (("basin_x", b.options.x), ("basin_y", b.options.y)):
        key = component_offset_key(axis.component)
        w.coordinate(
            dim, axis.values, axis.unit, f"initial offset of {axis.component} ({key})", component=axis.component
        )
    dims = ("basin_y", "basin_x")
    w.variable(
        "basin_outcome",
        b.outcome,
        dims,
        "1",
        "outcome of the walk from each start",
        flag_values=np.arange(len(OUTCOMES), dtype=np.int8),
        flag_meanings=" ".join(OUTCOMES),
        steps=b.options.steps,
        converged_steps=CONVERGED_STEPS,
        tolerance=CONVERGENCE_TOLERANCE,
        fixed_point_offset=np.array(b.fixed_point_offset),
    )
    w.variable(
        "basin_distance", b.distance, dims, "1", f"RMS of (x - x*) / scatter over the last {CONVERGED_STEPS} states"
    )
    w.variable("basin_exchanges", b.exchanges, dims, "1", "support exchanges made")


def is_stability_file(path) -> bool:
    """Whether ``path`` is an HDF5 file whose root attribute ``kind`` is ``mlflc-stability``.

    Parameters
    ----------
    path : str or pathlib.Path
        Any path.

    Returns
    -------
    bool
        False also for a missing or unreadable file.
    """
    return file_kind(path) == KIND


def read_stability(path) -> dict:
    """The numbers of a stability file for drawing: attrs, multipliers, basin (or None).

    Every dataset read is checked against the layout of :func:`write_stability` first.

    Parameters
    ----------
    path : str or pathlib.Path
        The stability file.

    Returns
    -------
    dict
        The stored attributes and datasets the figures draw.

    Raises
    ------
    StabilityError
        A missing, partial, foreign or damaged file; the message names the file and the dataset.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        if _being_written(path):
            raise StabilityError(f"{path}: still being written (or interrupted): only a partial file of it exists")
        raise StabilityError(f"{path}: no such stability file")
    if not is_stability_file(path):
        raise StabilityError(f"{path}: not an mlflc stability file (no kind = {KIND!r} attribute)")
    try:
        with h5py.File(path, "r") as f:
            return _read(StoredFile(f, path, StabilityError, "stability"))
    except (OSError, RuntimeError) as exc:  # HDF5 cannot read a damaged block
        raise StabilityError(f"{path}: damaged stability file ({exc})") from None


def _read(stability: StoredFile) -> dict:
    n = len(COMPONENTS)
    f = stability.f
    # An estimate the map is too rough for is NaN.
    out = {
        "attrs": {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()},
        "multipliers": {
            label: stability.array(f"multipliers_{label}_re", (n,), nan=True)
            + 1j * stability.array(f"multipliers_{label}_im", (n,), nan=True)
            for label in ("fd", "fit")
        },
        "max_modulus": {
            label: tuple(
                float(stability.array(f"max_modulus_{label}{end}", (), nan=True)) for end in ("", "_low", "_high")
            )
            for label in ("fd", "fit")
        },
        "basin": None,
    }
    for name in ("title", "verdict"):
        stability.text(name)
    stability.experiment("stability")
    if stability.has("basin_outcome"):
        x, y = stability.array("basin_x", (None,)), stability.array("basin_y", (None,))
        for name, axis in (("basin_x", x), ("basin_y", y)):
            if axis.size < 2 or not (np.diff(axis) > 0).all():
                stability.fail(f"/{name} is not an increasing axis of at least two offsets")
        out["basin"] = {
            "x": x,
            "y": y,
            "x_component": stability.text("component", COMPONENTS, of="basin_x"),
            "y_component": stability.text("component", COMPONENTS, of="basin_y"),
            "x_units": stability.text("units", of="basin_x"),
            "y_units": stability.text("units", of="basin_y"),
            "outcome": stability.array("basin_outcome", (y.size, x.size), "integer", codes=range(len(OUTCOMES))),
            "steps": stability.integer("steps", 1, of="basin_outcome"),
            "tolerance": float(stability.numbers("tolerance", of="basin_outcome")),
            "fixed_point_offset": tuple(
                float(v) for v in stability.numbers("fixed_point_offset", 2, of="basin_outcome")
            ),
        }
    return out
