"""What the plot tests share: short runs written with the real run-directory writer, and checks."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import yaml

from conftest import FIG09, invoke
from mlflc.config import load_config
from mlflc.ensemble import run_simulation_into

#: Resolution of the figures the tests write (small, for speed; what is drawn does not depend on it).
DPI = 50

#: A 1.2 s walk with a speed change at 0.5 s.
SPEED_CHANGE = """\
name: plot_speed_change
gait:
  schedule:
    - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
    - {from: 0.5, theta_m_deg: 20, T_m: 0.4}
simulation: {duration: 1.2}
"""


def make_run(out: Path, config: Path, *overrides: str) -> Path:
    """Simulate ``config`` (with dotted overrides) into a new run directory under ``out``."""
    run_dir, _, _, _ = run_simulation_into(out, load_config(config, list(overrides)), ["test"], datetime.now(UTC))
    return run_dir


def make_sweep(folder: Path, name: str, axes: dict) -> Path:
    """Run a sweep of 0.2 s walks around the Fig. 9 design over ``axes`` (a ``grid`` or ``random`` entry)."""
    spec = {"name": name, "base": str(FIG09), "overrides": {"simulation.duration": 0.2}} | axes
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    result = invoke("sweep-poles", path, "--workers", 1, "--out", folder, "--json")
    assert result.exit_code == 0, result.output
    return folder / f"{name}.h5"


def speed_change_config(folder: Path) -> Path:
    config = folder / "speed_change.yaml"
    config.write_text(SPEED_CHANGE)
    return config


def one_line_error(result) -> str:
    """The single ``plot: ...`` line of a command that exited 2 without a traceback."""
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plot: "), result.stderr
    assert "Traceback" not in result.output
    return lines[0]


def lines_by_gid(fig) -> dict:
    return {line.get_gid(): line for ax in fig.axes for line in ax.lines if line.get_gid()}


def image_size(fig, dpi):
    """Pixels of a saved figure: Agg truncates size × dpi (no tight bounding box is used)."""
    width, height = fig.get_size_inches()
    return int(width * dpi), int(height * dpi)


def files_under(folder: Path) -> dict:
    """Every file below ``folder`` with its size and modification time (to see what a command touched)."""
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()}
