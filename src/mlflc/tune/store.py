"""What a search leaves in its output folder besides the study: ``tune.h5`` and the winner's experiments.

``tune.h5`` is netCDF-4 (``xarray.open_dataset(path, engine="h5netcdf")`` reads it), written
under a temporary name and renamed when complete::

    attrs: kind = "mlflc-tune", name, mlflc_version, created_utc, spec_yaml (the fingerprint as JSON),
           sampler, storage, objectives, constraints (their labels, in order)
    /trial (trial) the trial's number;  /state (trial) COMPLETE, FAIL, RUNNING, WAITING
    /parameter (parameter) the dotted keys;  /params (trial, parameter)
    /objective (objective);  /values (trial, objective) as the search told them
    /check (check) each constraint in each of its scenarios;  /violation (trial, check) relative, <= 0 holds
    /feasible, /stopped (trial) int8;  /members_run, /rk4_steps (trial);  /seconds (trial) s
    /scenario (scenario);  /walked (trial, scenario) members that walked the whole duration
    /certified (design) the trial of each certified design, best held-out first;
    /held_out_walked, /held_out_low, /held_out_high (design, scenario) with the Wilson interval
    /held_out_values (design, objective);  /held_out_feasible (design) int8
    /max_multiplier, /push_forward, /push_backward (design, scenario), NaN where not measured

``best.yaml`` is the winner on the first scenario with the held-out ensemble; ``best-<scenario>.yaml``
on each other scenario.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..storage import atomic_write, utc_stamp, write_text
from .certify import Certified, design_data
from .search import is_feasible, outcome
from .spec import TuneSpec

KIND = "mlflc-tune"
TUNE_FILE = "tune.h5"


def _nan(value) -> float:
    return float("nan") if value is None else float(value)


def dataset(study, spec: TuneSpec, certified: list[Certified], created, storage: str):
    """The study and the certification as an :class:`xarray.Dataset` (module docstring).

    Parameters
    ----------
    study : optuna.Study
    spec : TuneSpec
    certified : list of Certified
        Best held-out first.
    created : datetime.datetime
    storage : str
        The study's storage URL (without a password).
    """
    import xarray as xr

    trials = study.get_trials(deepcopy=False)
    keys = [p.key for p in spec.space]
    checks = spec.checks
    scenarios = [s.name for s in spec.scenarios]
    n = len(trials)

    def column(get, width=None, fill=np.nan):
        shape = (n,) if width is None else (n, width)
        out = np.full(shape, fill, dtype=float)
        for i, t in enumerate(trials):
            value = get(t)
            if value is not None:
                out[i] = value
        return out

    ds = xr.Dataset(
        {
            "state": ("trial", np.array([t.state.name for t in trials], dtype=str)),
            "params": (("trial", "parameter"), column(lambda t: [_nan(t.params.get(k)) for k in keys], len(keys))),
            "values": (
                ("trial", "objective"),
                column(lambda t: t.values if t.values else None, len(spec.objectives)),
            ),
            "violation": (
                ("trial", "check"),
                column(lambda t: outcome(t).get("violations") or None, len(checks)),
            ),
            "feasible": ("trial", np.array([int(is_feasible(t)) for t in trials], dtype=np.int8)),
            "stopped": ("trial", np.array([int(bool(outcome(t).get("stopped"))) for t in trials], dtype=np.int8)),
            "members_run": ("trial", column(lambda t: outcome(t).get("members_run"))),
            "rk4_steps": ("trial", column(lambda t: outcome(t).get("rk4_steps"))),
            "seconds": ("trial", column(lambda t: outcome(t).get("seconds")), {"units": "s"}),
            "walked": (
                ("trial", "scenario"),
                column(
                    lambda t: [outcome(t)["walked"][s] for s in scenarios] if "walked" in outcome(t) else None,
                    len(scenarios),
                ),
            ),
        },
        coords={
            "trial": [t.number for t in trials],
            "parameter": keys,
            "objective": [o.label for o in spec.objectives],
            "check": checks,
            "scenario": scenarios,
        },
        attrs={
            "kind": KIND,
            "name": spec.name,
            "mlflc_version": __version__,
            "created_utc": utc_stamp(created),
            "spec_yaml": json.dumps(spec.fingerprint, sort_keys=True),
            "sampler": spec.sampler,
            "storage": storage,
            "members": spec.members,
            "certify_members": spec.certify_members,
            "certify_seed": spec.certify_seed,
        },
    )
    if certified:
        m = len(certified)

        def table(get):
            return np.array([[_nan(get(c, s)) for s in scenarios] for c in certified])

        ds = ds.assign(
            held_out_walked=(("design", "scenario"), table(lambda c, s: c.held_out["walked"][s])),
            held_out_low=(("design", "scenario"), table(lambda c, s: c.held_out["wilson"][s][0])),
            held_out_high=(("design", "scenario"), table(lambda c, s: c.held_out["wilson"][s][1])),
            held_out_values=(("design", "objective"), np.array([c.held_out["values"] for c in certified], dtype=float)),
            held_out_feasible=("design", np.array([int(c.feasible) for c in certified], dtype=np.int8)),
            max_multiplier=(("design", "scenario"), table(lambda c, s: c.stability.get(s, {}).get("max_multiplier"))),
            push_forward=(("design", "scenario"), table(lambda c, s: c.stability.get(s, {}).get("push_forward"))),
            push_backward=(("design", "scenario"), table(lambda c, s: c.stability.get(s, {}).get("push_backward"))),
        ).assign_coords(certified=("design", [c.number for c in certified]), design=np.arange(m))
    return ds


def write_dataset(ds, out: Path) -> Path:
    """Write ``tune.h5`` into ``out`` (replacing the previous one: the study is the record).

    Parameters
    ----------
    ds : xarray.Dataset
        :func:`dataset`.
    out : pathlib.Path
    """
    path = Path(out) / TUNE_FILE
    with atomic_write(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return path


def write_best(spec: TuneSpec, winner: Certified, out: Path) -> list[Path]:
    """``best.yaml`` (the first scenario) and ``best-<scenario>.yaml`` (the others) of the winner.

    Parameters
    ----------
    spec : TuneSpec
    winner : Certified
    out : pathlib.Path

    Returns
    -------
    list of pathlib.Path
    """
    paths = []
    for i, scenario in enumerate(spec.scenarios):
        data = design_data(spec, scenario.name, winner.params)
        data["description"] = (
            f"mlflc tune {spec.name}: trial {winner.number}, held-out {winner.held_out['walked'][scenario.name]}"
            f"/{spec.certify_members} walked. " + str(data.get("description", ""))
        ).strip()
        path = Path(out) / ("best.yaml" if i == 0 else f"best-{scenario.name}.yaml")
        paths.append(write_text(path, yaml.safe_dump(data, sort_keys=False, allow_unicode=True)))
    return paths
