"""Run directories and the ``result.h5`` contract that every other command reads.

Layout (every dataset has a ``units`` attribute; gzip compression)::

    /                 attrs: mlflc_version, created_utc, config_yaml, config_sha256, status
    /time             (n,)   s, a dimension scale of every series below
    /q /q_ref         (n, 3) rad    [stance, torso, swing], current support frame
    /qd /qd_ref       (n, 3) rad/s
    /torque           (n, 3) N·m    motor torques [ankle, hip–torso, hip–swing]
    /surface          (n, 3) 1      switching-surface values S1–S3
    /stance_foot /hip /torso_com /swing_foot   (n, 2) m, world frame
    /steps/{time, duration, length, stance_angle, hip_height}   one row per touchdown
    /design/{poles_re, poles_im, char_poly, scaling_factors (3, 6), gains (3,)}
    /metrics          attrs named as in :mod:`mlflc.metrics`

A run directory ``runs/<name>-<UTC time>-<hash>/`` holds ``result.h5``, the resolved
``config.yaml`` and ``meta.json``. Files are written under temporary names and renamed when
complete, so an interrupted run never leaves a file that looks finished.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import numpy as np

from . import __version__

SERIES_UNITS = {
    "q": "rad", "qd": "rad/s", "q_ref": "rad", "qd_ref": "rad/s", "torque": "N*m", "surface": "1",
    "stance_foot": "m", "hip": "m", "torso_com": "m", "swing_foot": "m",
}
STEP_UNITS = {"time": "s", "duration": "s", "length": "m", "stance_angle": "rad", "hip_height": "m"}
DESIGN_UNITS = {"poles_re": "1/s", "poles_im": "1/s", "char_poly": "1", "scaling_factors": "1", "gains": "N*m"}
METRIC_UNITS = {
    "performance_index": "1", "rms_error_deg": "deg", "max_error_deg": "deg", "rise_time": "s", "steps": "1",
    "distance": "m", "mean_speed": "m/s", "peak_torque": "N*m", "energy": "J", "wall_time": "s",
    "steps_per_second": "1/s",
}
PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "h5py", "pydantic", "typer", "pyyaml", "matplotlib")


class ResultFileError(Exception):
    """A path that is not a complete run file; the message is meant for the user as is."""


def utc_now() -> datetime:
    return datetime.now(timezone.utc)


def utc_stamp(moment: datetime) -> str:
    return moment.strftime("%Y%m%dT%H%M%SZ")


def new_run_dir(out_root: Path, name: str, config_sha256: str, moment: datetime) -> Path:
    """Create a fresh run directory; never reuses an existing one."""
    out_root.mkdir(parents=True, exist_ok=True)
    base = f"{name}-{utc_stamp(moment)}-{config_sha256[:8]}"
    for k in range(1, 10_000):
        path = out_root / (base if k == 1 else f"{base}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise RuntimeError(f"cannot create a run directory under {out_root}")


def _dataset(group, name, data, units):
    ds = group.create_dataset(name, data=np.asarray(data), compression="gzip", compression_opts=4, shuffle=True)
    ds.attrs["units"] = units
    return ds


def write_result(path: Path, result, created: datetime) -> None:
    """Write ``result`` (a :class:`mlflc.simulation.SimulationResult`) to ``path`` atomically."""
    import h5py

    tmp = path.with_name(path.name + ".partial")
    experiment = result.experiment
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["mlflc_version"] = __version__
            f.attrs["created_utc"] = created.isoformat()
            f.attrs["config_yaml"] = experiment.to_yaml()
            f.attrs["config_sha256"] = experiment.sha256()
            f.attrs["status"] = result.status
            time_ds = _dataset(f, "time", result.time, "s")
            time_ds.make_scale("time")
            for name, units in SERIES_UNITS.items():
                ds = _dataset(f, name, getattr(result, name), units)
                ds.dims[0].attach_scale(time_ds)
            steps = f.create_group("steps")
            for name, units in STEP_UNITS.items():
                _dataset(steps, name, result.steps[name], units)
            design = f.create_group("design")
            for name, units in DESIGN_UNITS.items():
                _dataset(design, name, result.design[name], units)
            metrics = f.create_group("metrics")
            for name, value in result.metrics.items():
                metrics.attrs[name] = value
                metrics.attrs[f"{name}_units"] = METRIC_UNITS[name]
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def git_commit() -> str | None:
    """The commit of the mlflc source tree, if it is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def package_versions() -> dict:
    versions = {"python": sys.version.split()[0]}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_run(out_root: Path, result, argv, started: datetime) -> Path:
    """Write a complete run directory for one simulation result and return its path."""
    experiment = result.experiment
    run_dir = new_run_dir(out_root, experiment.name, experiment.sha256(), started)
    try:
        write_text_atomic(run_dir / "config.yaml", experiment.to_yaml())
        write_result(run_dir / "result.h5", result, started)
        meta = {
            "mlflc_version": __version__,
            "packages": package_versions(),
            "git_commit": git_commit(),
            "argv": list(argv),
            "started_utc": started.isoformat(),
            "finished_utc": utc_now().isoformat(),
            "status": result.status,
            "config_sha256": experiment.sha256(),
        }
        write_text_atomic(run_dir / "meta.json", json.dumps(meta, indent=2) + "\n")
    except BaseException:
        for child in run_dir.iterdir():
            child.unlink()
        run_dir.rmdir()
        raise
    return run_dir


def result_path(path) -> Path:
    """``result.h5`` of a run directory, or the file itself."""
    path = Path(path)
    return path / "result.h5" if path.is_dir() else path


def open_result(path):
    """Open a complete run file for reading, or raise :class:`ResultFileError` with a clear message."""
    import h5py

    file = result_path(path)
    if not file.exists():
        partial = file.with_name(file.name + ".partial")
        if partial.exists():
            raise ResultFileError(f"{file}: still being written (or interrupted): only {partial.name} exists")
        raise ResultFileError(f"{path}: no such run file or run directory")
    try:
        f = h5py.File(file, "r")
    except OSError as exc:
        raise ResultFileError(f"{file}: not a readable HDF5 file ({exc})") from None
    missing = [k for k in ("time", "q", "q_ref", "steps", "design", "metrics") if k not in f]
    if missing or "status" not in f.attrs:
        f.close()
        raise ResultFileError(f"{file}: not an mlflc run file (missing {', '.join(missing) or 'status'})")
    return f
