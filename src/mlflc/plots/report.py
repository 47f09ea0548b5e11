"""``index.html``: every figure of a run with its configuration and metrics, for a report.

A page per run (:func:`write_index`) and, for several runs, one page for all of them with
the ``compare`` figure and links to the runs' pages (:func:`write_shared_index`). Links are
relative, so a folder of pages can be moved or zipped with what it shows.
"""

from __future__ import annotations

import html
import json
import math
import os
from pathlib import Path

import numpy as np
import yaml

from ..storage import write_text
from .compare import TABLE_COLUMNS, table_rows
from .style import format_poles

#: Significant digits of the floats in the configuration shown on a page: DBL_DIG, the most
#: a double reproduces for every decimal, so values typed in a config show as typed and
#: values derived from them (I1 = m1·l1²/12) without the last bit of their rounding.
CONFIG_DIGITS = 15

#: What each kind shows, as the caption under its figure in ``index.html``.
CAPTIONS = {
    "trajectories": "Joint angles θ1 (stance leg), θ2 (torso), θ3 (swing leg) against time; dotted desired, "
    "solid actual (cf. Figs. 7, 9, 11, 13). Angles are in the current support frame, so θ1 and θ3 "
    "trade values at each touchdown (dashed verticals); shaded bands alternate with the gait-speed "
    "segments, as the schedule asks them; a solid line marks the touchdown where a change took effect (E17).",
    "stick": "Stick diagram in the world frame (cf. Figs. 8, 10, 12, 14): stance leg, torso to its centre of mass, "
    "swing leg (dashed), drawn at a regular interval, wrapped into rows of equal scale; triangles mark "
    "the footholds, the grey line is the hip path.",
    "torques": "Motor torques per joint with their saturation levels. With decoupled actuation (E5) the "
    "controller outputs u = B·T saturate at ±G_u and the motor torques T = B⁻¹u at ±|B⁻¹|·G_u.",
    "surfaces": "Switching-surface values S1–S3 (Eqs. 13–15; the normalized inputs of the FSC cascade) and the "
    "tracking errors x_i = θi − θi*.",
    "phase": "Phase portraits θ against θ̇ per joint, desired dotted and actual solid. Left, the whole run (the "
    "lines break at each leg swap; a steady gait closes into a limit cycle, one per speed segment); right, one "
    "step from touchdown to touchdown (circle: start, square: end), named in its title.",
    "steps": "Per touchdown: step length, step duration and hip height, against the values of the gait each step "
    "ran under (a speed change takes effect at a touchdown, marked by a line, E17; diamonds mark the transition "
    "steps; shading shows the schedule as asked).",
    "stability": "Lemma 3 along the run (E18): per surface the margin G_l,u − |F_l|/g_l, which is positive where "
    "the de-normalized gain satisfies Eq. (20), and the fraction of time each MISO controller Γ_l spends "
    "inside its boundary layer (|u_l| < G_l,u), where the FSC is not saturated.",
    "fsc": "The Fuzzy Suction Controller surface (Fig. 3, Lemma 1): output over the normalized inputs with "
    "contours at the output levels, the switching line E_e + E_c = 0 and the rule centres; right, the "
    "section across the switching line (it is not clip(E_e + E_c), E10).",
    "animate": "The walking stick figure, the view following the hip: stance leg, torso to its centre of mass, "
    "swing leg (dashed), footholds and the hip path so far.",
    "compare": "Fig. 6-style overlay of the time responses of the compared runs (runs by line style) and the "
    "Table 2 comparison: performance index (Eq. 4, E6) and rise time per joint (E7).",
}

TITLES = {
    "trajectories": "Joint trajectories",
    "stick": "Stick diagram",
    "torques": "Motor torques",
    "surfaces": "Switching surfaces and tracking errors",
    "phase": "Phase portraits",
    "steps": "Steps",
    "stability": "Lemma 3 and the boundary layer",
    "fsc": "FSC control surface",
    "animate": "Animation",
    "compare": "Comparison (Fig. 6, Table 2)",
}

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1200px;
       padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; }
h2 { font-size: 1.15em; margin-top: 2em; border-bottom: 1px solid #ddd; padding-bottom: 0.2em; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f2f2f2; }
figure { margin: 1em 0; }
figure img, figure object, figure video { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; max-width: 60em; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
.status-completed { color: #1b7f3b; } .status-fell, .status-diverged { color: #b00020; }
nav a { margin-right: 1em; }
"""


def _value_text(value) -> str:
    values = np.atleast_1d(np.asarray(value, dtype=float))
    text = ", ".join("—" if not math.isfinite(v) else f"{v:.5g}" for v in values)
    return text if values.size == 1 else f"[{text}]"


def _metrics_table(run) -> str:
    from ..metrics import BY_NAME

    rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td class='num'>{html.escape(_value_text(value))}</td>"
        f"<td>{html.escape(BY_NAME[name].unit if name in BY_NAME else '')}</td></tr>"
        for name, value in run.metrics.items()
    )
    return f"<table><tr><th>metric</th><th>value</th><th>unit</th></tr>{rows}</table>"


def _schedule_table(run) -> str:
    rows = "".join(
        f"<tr><td class='num'>{start:g}</td><td class='num'>{stop:g}</td><td class='num'>{theta:g}</td>"
        f"<td class='num'>{period:g}</td></tr>"
        for start, stop, theta, period in run.schedule
    )
    return f"<table><tr><th>from (s)</th><th>to (s)</th><th>θm (deg)</th><th>T_m (s)</th></tr>{rows}</table>"


def _steps_table(run) -> str:
    steps = run.steps
    if not steps["time"].size:
        return "<p>No touchdown in this run.</p>"
    rows = "".join(
        f"<tr><td class='num'>{k + 1}</td><td class='num'>{t:.3f}</td><td class='num'>{d:.3f}</td>"
        f"<td class='num'>{length:.3f}</td><td class='num'>{np.degrees(a):.2f}</td><td class='num'>{h:.3f}</td></tr>"
        for k, (t, d, length, a, h) in enumerate(
            zip(steps["time"], steps["duration"], steps["length"], steps["stance_angle"], steps["hip_height"])
        )
    )
    return (
        "<table><tr><th>step</th><th>touchdown (s)</th><th>duration (s)</th><th>length (m)</th>"
        f"<th>stance angle (deg)</th><th>hip height (m)</th></tr>{rows}</table>"
    )


class _ReadableDumper(yaml.SafeDumper):
    """YAML with floats to :data:`CONFIG_DIGITS` significant digits (for reading, not for reproducing)."""


def _represent_float(dumper, value: float):
    if not math.isfinite(value):
        return yaml.SafeDumper.represent_float(dumper, value)
    text = f"{value:.{CONFIG_DIGITS}g}"
    # YAML 1.1 reads a float only with a point: 1500 → 1500.0, 1e-05 → 1.0e-05.
    if "." not in text:
        mantissa, _, exponent = text.partition("e")
        text = f"{mantissa}.0" + (f"e{exponent}" if exponent else "")
    return dumper.represent_scalar("tag:yaml.org,2002:float", text)


_ReadableDumper.add_representer(float, _represent_float)


def readable_config(experiment) -> str:
    """The resolved experiment as YAML for a page, floats to :data:`CONFIG_DIGITS` digits.

    The stored YAML writes every float by its shortest round-trip ``repr``, which for a
    derived value shows the rounding of the arithmetic (``I1: 0.8849971500000001`` for
    12.2 · 0.933² / 12); the exact text stays in the run's ``config.yaml``.

    Parameters
    ----------
    experiment : mlflc.config.Experiment
        The resolved experiment.

    Returns
    -------
    str
        The YAML text.
    """
    return yaml.dump(experiment.to_dict(), Dumper=_ReadableDumper, sort_keys=False, allow_unicode=True)


def _relative(path: Path, index_dir: Path) -> str:
    return html.escape(Path(os.path.relpath(path, index_dir)).as_posix())


def _figure_html(kind: str, path: Path, index_dir: Path) -> str:
    rel = _relative(path, index_dir)
    title = html.escape(TITLES.get(kind, kind))
    if path.suffix == ".pdf":
        body = (
            f"<object data='{rel}' type='application/pdf' width='100%' height='700'><a href='{rel}'>{rel}</a></object>"
        )
    elif path.suffix == ".mp4":
        body = f"<video src='{rel}' controls loop muted preload='metadata'></video>"
    else:
        body = f"<a href='{rel}'><img src='{rel}' alt='{title}' loading='lazy'></a>"
    caption = html.escape(CAPTIONS.get(kind, ""))
    return (
        f"<h2 id='{html.escape(kind)}'>{title}</h2><figure>{body}"
        f"<figcaption>{caption} <a href='{rel}'>[{html.escape(path.name)}]</a></figcaption></figure>"
    )


def _page(title: str, body: str) -> str:
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{STYLE}</style></head><body>
{body}
</body></html>
"""


def _config_html(run, out_dir: Path) -> str:
    stored = run.run_dir / "config.yaml"
    exact = (
        f" The exact text, to reproduce the run: <a href='{_relative(stored, out_dir)}'>config.yaml</a>."
        if stored.is_file()
        else ""
    )
    return (
        f"<h2 id='config'>Configuration (resolved)</h2><p>Floats to {CONFIG_DIGITS} significant digits.{exact}</p>"
        f"<pre>{html.escape(readable_config(run.experiment))}</pre>"
    )


def write_index(run, figures: dict, out_dir: Path, shared_index: Path | None = None) -> Path:
    """Write ``out_dir/index.html`` showing ``figures`` (kind → file) with the run's config and metrics.

    Parameters
    ----------
    run : mlflc.run.Run
    figures : dict of str to Path
        The files to show, in order (``animate`` as a GIF image or an MP4 video).
    out_dir : Path
        Where the page goes; links are relative to it, so the folder can be moved or zipped.
    shared_index : Path, optional
        The page of all runs drawn together, linked from the navigation.

    Returns
    -------
    Path
    """
    meta_file = run.run_dir / "meta.json"
    meta = {}
    if meta_file.is_file():
        try:
            meta = json.loads(meta_file.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            meta = {}
    facts = [
        ("run directory", str(run.run_dir.resolve())),
        ("description", run.experiment.description or ""),
        ("status", run.status),
        ("poles", format_poles(run.poles)),
        ("G_u (N·m)", ", ".join(f"{g:g}" for g in run.design["gains"])),
        ("actuation", run.experiment.controller.actuation),
        ("impact", run.experiment.simulation.impact),
        ("duration (s)", f"{run.experiment.simulation.duration:g}"),
        ("mlflc version", str(meta.get("mlflc_version", ""))),
        ("git commit", str(meta.get("git_commit") or "")),
        ("started (UTC)", str(meta.get("started_utc", ""))),
    ]
    fact_rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in facts if v)
    nav = "".join(f"<a href='#{html.escape(k)}'>{html.escape(TITLES.get(k, k))}</a>" for k in figures)
    if shared_index is not None:
        nav += f"<a href='{_relative(shared_index, out_dir)}'>All runs drawn together</a>"
    sections = "".join(_figure_html(kind, path, out_dir) for kind, path in figures.items())
    status = html.escape(run.status)
    body = f"""<h1>{html.escape(run.name)} <span class="status-{status}">({status})</span></h1>
<nav>{nav}<a href="#metrics">Metrics</a><a href="#steps-table">Touchdowns</a><a href="#config">Configuration</a></nav>
<table>{fact_rows}</table>
<h2>Speed schedule</h2>{_schedule_table(run)}
{sections}
<h2 id="metrics">Metrics</h2>{_metrics_table(run)}
<h2 id="steps-table">Touchdowns</h2>{_steps_table(run)}
{_config_html(run, out_dir)}"""
    return write_text(out_dir / "index.html", _page(f"{run.name} — mlflc run", body))


def write_shared_index(runs, pages, figures: dict, out_dir: Path) -> Path:
    """Write ``out_dir/index.html`` for several runs: their Table 2 rows, links to their pages, ``figures``.

    Parameters
    ----------
    runs : list of mlflc.run.Run
    pages : list of Path
        Each run's ``index.html``, in the order of ``runs``.
    figures : dict of str to Path
        What belongs to all of them (``compare``), in order.
    out_dir : Path

    Returns
    -------
    Path
    """
    header = "".join(f"<th>{html.escape(c)}</th>" for c in TABLE_COLUMNS)
    rows = "".join(
        f"<tr><td><a href='{_relative(page, out_dir)}'>{html.escape(row[0])}</a></td>"
        + "".join(f"<td>{html.escape(cell)}</td>" for cell in row[1:])
        + f"<td>{html.escape(str(run.run_dir.resolve()))}</td></tr>"
        for run, page, row in zip(runs, pages, table_rows(runs))
    )
    sections = "".join(_figure_html(kind, path, out_dir) for kind, path in figures.items())
    names = " vs ".join(run.name for run in runs)
    body = (
        f"<h1>{html.escape(names)}</h1><p>{len(runs)} runs drawn together; each name links to the run's page.</p>"
        f"<table><tr>{header}<th>run directory</th></tr>{rows}</table>{sections}"
    )
    return write_text(out_dir / "index.html", _page(f"{names} — mlflc runs", body))
