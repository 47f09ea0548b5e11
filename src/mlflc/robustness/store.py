"""The robustness file: MFPT against a disturbance's size and parameter margins, one netCDF-4 file per design.

``<out>/<name>-robustness-<UTC time>.nc`` (``-k`` added where taken), written under a temporary
name and renamed when complete, never replacing a file; ``xarray.open_dataset(path)`` reads it::

    attrs: kind = "mlflc-robustness", name, mlflc_version, created_utc, config_yaml, members,
           budget_steps, level, seed, estimates (what each estimate is), margin_threshold,
           axis (SIZE's name), plot_scale, plot_label
    /SIZE (SIZE): terrain_std, m, or push_impulse_std, N*s;  /member (member)
    /mfpt_{long_walks,chain}{,_low,_high} (SIZE) steps completed before the failure
    /bounded_{long_walks,chain} (SIZE) int8: 0 where the figure is a lower bound only
    /chain_eigenvalue{,_low,_high}, /chain_cells, /falls, /wall_time (SIZE)
    /steps (SIZE, member) steps each walk completed;  /fell, /stalled (SIZE, member) int8
    /parameter (parameter) the keys of the margins;  /margin_holds, /margin_fails (parameter) 1
    /probe_error, /probe_walked (parameter, probe) each ensemble of the bisection, NaN-padded

The MFPT's variables are there when sizes were walked, the margins' when keys were given.
"""

from __future__ import annotations

from contextlib import suppress
from pathlib import Path

import numpy as np

from .. import __version__
from ..stability.intervals import CONFIDENCE
from ..storage import atomic_write, file_kind, utc_stamp
from .margins import Margin
from .mfpt import MFPTEstimate
from .walks import Axis, MFPTPoint

KIND = "mlflc-robustness"
#: What each estimate is, stored in the file.
ESTIMATES = (
    "long_walks: censored geometric MLE from the steps each walk completed, Clopper-Pearson interval; "
    "chain: metastable Markov chain on a k-means mesh of the visited post-touchdown states and touchdown "
    "heights, transitions counted from the same walks, Dirichlet posterior interval (Byl & Tedrake 2009)"
)
STEPS_UNITS = "steps completed before the fall"


def dataset(
    points: list[MFPTPoint],
    margins: list[Margin],
    experiment,
    members: int,
    steps: int,
    seed: int,
    created,
    axis: Axis,
):
    """The analysis as an :class:`xarray.Dataset` (module docstring).

    Parameters
    ----------
    points : list of MFPTPoint
        The sizes walked (may be empty).
    margins : list of Margin
        The parameters' margins (may be empty).
    experiment : mlflc.config.Experiment
    members, steps, seed : int
        Walks per spread, the budget in steps, the seed.
    created : datetime.datetime
        When the analysis started, UTC.
    axis : Axis
        The disturbance whose sizes ``points`` walked (:data:`mlflc.robustness.walks.TERRAIN` or ``PUSH``).
    """
    import xarray as xr

    def estimates(name: str, of) -> dict:
        figures: list[MFPTEstimate] = [of(p) for p in points]
        out = {
            f"mfpt_{name}{suffix}": (
                axis.name,
                np.array([getattr(e, field) for e in figures], dtype=float),
                {"units": STEPS_UNITS, "long_name": f"MFPT ({name}){label}"},
            )
            for suffix, field, label in (
                ("", "value", ""),
                ("_low", "low", ", interval low"),
                ("_high", "high", ", interval high"),
            )
        }
        out[f"bounded_{name}"] = (
            axis.name,
            np.array([e.bounded for e in figures], dtype=np.int8),
            {"units": "1", "long_name": f"1 where the {name} MFPT is bounded above (else a lower bound)"},
        )
        return out

    data = (
        {}
        if not points
        else {
            **estimates("long_walks", lambda p: p.long_walks),
            **estimates("chain", lambda p: p.chain),
            **{
                f"chain_eigenvalue{suffix}": (
                    axis.name,
                    np.array([getattr(p.chain, f"eigenvalue{suffix}") for p in points], dtype=float),
                    {"units": "1", "long_name": "largest eigenvalue of the chain's transient block" + label},
                )
                for suffix, label in (("", ""), ("_low", ", interval low"), ("_high", ", interval high"))
            },
            "chain_cells": (
                axis.name,
                np.array([p.cells for p in points]),
                {"units": "1", "long_name": "mesh cells"},
            ),
            "falls": (
                axis.name,
                np.array([int(p.fell.sum()) for p in points]),
                {"units": "1", "long_name": "walks that failed: fell, diverged or stalled"},
            ),
            "wall_time": (
                axis.name,
                np.array([p.wall_time for p in points]),
                {"units": "s", "long_name": "wall time"},
            ),
            "steps": (
                (axis.name, "member"),
                np.array([p.steps for p in points]),
                {"units": "1", "long_name": "steps each walk completed"},
            ),
            "fell": (
                (axis.name, "member"),
                np.array([p.fell for p in points], dtype=np.int8),
                {"units": "1", "long_name": "1 where the walk failed before the budget: fell, diverged or stalled"},
            ),
            "stalled": (
                (axis.name, "member"),
                np.array([p.stalled for p in points], dtype=np.int8),
                {"units": "1", "long_name": "1 where the walk stopped stepping (counted as a failure)"},
            ),
        }
    )
    coords = (
        {}
        if not points
        else {
            axis.name: (
                axis.name,
                np.array([p.size for p in points]),
                {"units": axis.units, "long_name": axis.long_name},
            ),
            "member": ("member", np.arange(members), {"units": "1", "long_name": "walk"}),
        }
    )
    if margins:
        probes = max(len(m.probes) for m in margins)
        padded = np.full((len(margins), probes, 2), np.nan)
        for i, m in enumerate(margins):
            padded[i, : len(m.probes)] = m.probes
        coords["parameter"] = ("parameter", np.array([m.key for m in margins]), {"long_name": "config key"})
        coords["probe"] = ("probe", np.arange(probes), {"units": "1", "long_name": "ensemble of the bisection"})
        data |= {
            "margin_holds": (
                "parameter",
                np.array([m.holds for m in margins]),
                {"units": "1", "long_name": "largest relative error found to keep the walk fraction"},
            ),
            "margin_fails": (
                "parameter",
                np.array([m.fails for m in margins]),
                {"units": "1", "long_name": "smallest relative error above it found not to (NaN: none)"},
            ),
            "probe_error": (
                ("parameter", "probe"),
                padded[..., 0],
                {"units": "1", "long_name": "relative error of the ensemble"},
            ),
            "probe_walked": (
                ("parameter", "probe"),
                padded[..., 1],
                {"units": "1", "long_name": "fraction of its members that walked the duration"},
            ),
        }
    attrs = {
        "kind": KIND,
        "name": experiment.name,
        "mlflc_version": __version__,
        "created_utc": created.isoformat(),
        "config_yaml": experiment.to_yaml(),
        "members": members,
        "budget_steps": steps,
        "level": points[0].long_walks.level if points else CONFIDENCE,
        "seed": seed,
        "estimates": ESTIMATES,
        "axis": axis.name,
        "plot_scale": axis.plot_scale,
        "plot_label": axis.plot_label,
        "margin_threshold": margins[0].threshold if margins else np.nan,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def free_path(out_dir, stem: str, suffix: str) -> Path:
    """``out_dir/stem + suffix``, or with ``-2``, ``-3`` … added, the first name not taken.

    Parameters
    ----------
    out_dir : str or pathlib.Path
    stem, suffix : str
    """
    out_dir = Path(out_dir)
    k = 1
    while (path := out_dir / (f"{stem}{suffix}" if k == 1 else f"{stem}-{k}{suffix}")).exists():
        k += 1
    return path


def write_robustness(ds, out_dir, name: str, created) -> Path:
    """Write the dataset into ``out_dir`` under a new name (never replacing a file); returns the path.

    Parameters
    ----------
    ds : xarray.Dataset
        :func:`dataset`.
    out_dir : str or pathlib.Path
    name : str
        The experiment's name, which starts the file's.
    created : datetime.datetime
    """
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    while True:
        path = free_path(out_dir, f"{name}-robustness-{utc_stamp(created)}", ".nc")
        with suppress(FileExistsError), atomic_write(path, replace=False) as tmp:  # taken meanwhile: the next
            ds.to_netcdf(tmp, engine="h5netcdf")
            return path


def as_json(ds) -> dict:
    """The dataset's figures as JSON-ready data (NaN and infinities as null), one entry per spread.

    Parameters
    ----------
    ds : xarray.Dataset
    """
    from ..metrics import json_value

    def estimate(i: int, name: str) -> dict:
        return {
            "value": json_value(float(ds[f"mfpt_{name}"][i])),
            "low": json_value(float(ds[f"mfpt_{name}_low"][i])),
            "high": json_value(float(ds[f"mfpt_{name}_high"][i])),
            "bounded": bool(ds[f"bounded_{name}"][i]),
        }

    margins = ds["parameter"].values if "parameter" in ds.coords else []
    return {
        "members": int(ds.attrs["members"]),
        "budget_steps": int(ds.attrs["budget_steps"]),
        "level": float(ds.attrs["level"]),
        "units": STEPS_UNITS,
        "axis": ds.attrs["axis"],
        "axis_units": ds[ds.attrs["axis"]].attrs["units"] if ds.attrs["axis"] in ds.coords else None,
        "margins": [
            {
                "key": str(key),
                "holds": float(ds["margin_holds"][i]),
                "fails": json_value(float(ds["margin_fails"][i])),
                "threshold": float(ds.attrs["margin_threshold"]),
            }
            for i, key in enumerate(margins)
        ],
        "points": [
            {
                "size": float(size),
                "falls": int(ds["falls"][i]),
                "long_walks": estimate(i, "long_walks"),
                "chain": estimate(i, "chain"),
                "wall_time_s": float(ds["wall_time"][i]),
            }
            for i, size in enumerate(ds[ds.attrs["axis"]].values if ds.attrs["axis"] in ds.coords else [])
        ],
    }


def is_robustness_file(path) -> bool:
    """Whether ``path`` is a robustness file (its root attribute ``kind``).

    Parameters
    ----------
    path : str or pathlib.Path
    """
    return file_kind(path) == KIND


def read_robustness(path):
    """A robustness file as an :class:`xarray.Dataset`, loaded into memory (the file is closed).

    Parameters
    ----------
    path : str or pathlib.Path

    Raises
    ------
    ValueError
        Not a robustness file, or one that cannot be read.
    """
    import xarray as xr

    if not is_robustness_file(path):
        raise ValueError(f"{path}: not a robustness file (mlflc robustness writes them)")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.load()
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{path}: cannot be read as a robustness file ({exc})") from None
