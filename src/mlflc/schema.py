"""Every variable a run stores, declared once, and the layouts of the kernel's flat arrays.

:data:`VARIABLES` is the registry of what a ``result.h5`` holds besides its metrics (which
:mod:`mlflc.metrics` declares): each variable's name, group, dimensions, units, long name and
dtype, and whether the compiled kernel fills it. The kernel's record buffers (their order and
widths, :data:`RECORDED` and :data:`STEP_RECORDED`), the file writer
(:class:`mlflc.results.RunWriter`), the reader (:mod:`mlflc.runfile`) and the run in memory
(:func:`mlflc.simulation.simulate`) are all derived from it. Adding a stored series is one line
here and the kernel line that fills it (CONTRIBUTING.md).

:class:`Slots` lays out named slots of a flat float array by their widths, so the offsets of the
kernel's state vector and of its metric accumulators are computed, not typed, and cannot overlap.

Only the standard library and :mod:`mlflc.status` are imported: the command line reads this at
start-up.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from math import prod

from .status import LINKS, MOTORS

#: Coordinates of the fixed dimensions (stored as dimension scales beside the data).
COORDINATES: dict[str, tuple] = {
    "link": LINKS,
    "motor": MOTORS,
    "xy": ("x", "y"),
    "pole": tuple(range(5)),
    "power": (5, 4, 3, 2, 1, 0),
    "error": ("theta1", "theta1_rate", "theta2", "theta2_rate", "theta3", "theta3_rate"),
    "state": ("theta1", "theta2", "theta3", "theta1_rate", "theta2_rate", "theta3_rate"),
}

#: The statistics of an ensemble summary (dimension ``statistic`` of ``/ensemble``), in the order files store them.
STATISTICS = ("median", "q25", "q75", "min", "max")

#: The dimensions that grow as a run goes on: one row per stored sample, one per touchdown.
ROW_DIMENSIONS = ("time", "step")

#: The groups of a run file: the series at the root, then ``stability``, ``steps``, ``design``.
GROUPS = ("", "stability", "steps", "design")

#: Who fills a variable: the compiled kernel (its record or steps buffers), the run's sink from
#: the kernel's values (the world points), or the design, once per run.
SOURCES = ("kernel", "sink", "design")


@dataclass(frozen=True)
class Variable:
    """One stored variable of a run.

    Parameters
    ----------
    name : str
        Its name in its group (and the key of the run's dicts).
    group : str
        ``""`` (the file's root: the time series), ``"stability"`` (Lemma 3 along the run, E18),
        ``"steps"`` (a row per touchdown) or ``"design"``.
    dims : tuple of str
        Its dimensions, a row dimension (:data:`ROW_DIMENSIONS`) first where it has one; the
        others are :data:`COORDINATES`.
    units : str
        UDUNITS-style units (``1`` for a pure number).
    long_name : str
        What it is, for a reader of the file (the CF ``long_name`` attribute).
    source : str
        One of :data:`SOURCES`.
    dtype : str, optional
        NumPy dtype name of the stored values.
    """

    name: str
    group: str
    dims: tuple[str, ...]
    units: str
    long_name: str
    source: str
    dtype: str = "float64"

    @property
    def path(self) -> str:
        """Its path in a ``result.h5``: ``name``, or ``group/name``."""
        return f"{self.group}/{self.name}" if self.group else self.name

    @cached_property
    def trailing_shape(self) -> tuple[int, ...]:
        """The sizes of its dimensions after the row dimension (all of them for a design variable)."""
        dims = self.dims[1:] if self.dims and self.dims[0] in ROW_DIMENSIONS else self.dims
        return tuple(len(COORDINATES[d]) for d in dims)

    @cached_property
    def width(self) -> int:
        """Values per row: 0 for a scalar column (a 1-D buffer), else the product of :attr:`trailing_shape`."""
        return prod(self.trailing_shape) if self.trailing_shape else 0


def _series(name, dims, units, long_name, source="kernel"):
    return Variable(name, "", ("time", *dims), units, long_name, source)


def _lemma(name, dims, units, long_name):
    return Variable(name, "stability", ("time", *dims), units, long_name, "kernel")


def _step(name, dims, units, long_name):
    return Variable(name, "steps", ("step", *dims), units, long_name, "kernel")


def _design(name, dims, units, long_name):
    return Variable(name, "design", dims, units, long_name, "design")


#: Every stored variable; within a group and source, the order is the order of the kernel's buffers.
VARIABLES: tuple[Variable, ...] = (
    _series("time", (), "s", "time"),
    _series("q", ("link",), "rad", "joint angles, current support frame"),
    _series("qd", ("link",), "rad/s", "joint rates"),
    _series("q_ref", ("link",), "rad", "reference joint angles (Eqs. 5-7)"),
    _series("qd_ref", ("link",), "rad/s", "reference joint rates"),
    _series("torque", ("motor",), "N*m", "motor torques applied (after the limit, the delay and the lag)"),
    _series("torque_target", ("motor",), "N*m", "motor torques commanded (limited and delayed, not yet lagged)"),
    _series("surface", ("link",), "1", "switching-surface values S_l (Eq. 14)"),
    _series("stance_foot", ("xy",), "m", "stance foot, world frame"),
    _series("hip", ("xy",), "m", "hip, world frame", source="sink"),
    _series("torso_com", ("xy",), "m", "torso centre of mass, world frame", source="sink"),
    _series("swing_foot", ("xy",), "m", "swing foot, world frame", source="sink"),
    _lemma("g_lower", (), "s/(kg*m^2)", "g_l = smallest eigenvalue of the symmetric part of C0^T G (Eq. 19)"),
    _lemma("drift", ("link",), "1/s", "|F_l|: drift of surface l, C0^T (F - dY_d/dt)"),
    _lemma("needed_gain", ("link",), "N*m", "gain surface l needs, |F_l| / g_l (inf where g_l <= 0)"),
    _lemma("margin", ("link",), "N*m", "G_l,u - |F_l| / g_l: Lemma 3 holds where positive"),
    _lemma("in_boundary_layer", ("link",), "1", "1 where Gamma_l is unsaturated (inside its boundary layer)"),
    _step("time", (), "s", "touchdown time"),
    _step("duration", (), "s", "duration of the step that ended"),
    _step("length", (), "m", "step length (new stance foot ahead of the old)"),
    _step("rise", (), "m", "step rise (new stance foot above the old)"),
    _step("stance_angle", (), "rad", "stance-leg angle at touchdown"),
    _step("hip_height", (), "m", "hip height above the ground at touchdown"),
    _step("state_after", ("state",), "rad, rad/s", "state just after the support exchange, new support frame"),
    _step("segment", (), "1", "schedule segment of the step that starts here"),
    _step("transition", (), "1", "1 where the step that starts here is a transition step (E17)"),
    _design("poles_re", ("pole",), "1/s", "real parts of the switching-surface poles"),
    _design("poles_im", ("pole",), "1/s", "imaginary parts of the switching-surface poles"),
    _design("char_poly", ("power",), "1", "characteristic polynomial, highest power first (Eq. 26)"),
    _design("scaling_factors", ("link", "error"), "1", "normalized scaling factors G_l,j"),
    _design("gains", ("link",), "N*m", "de-normalized scaling factors G_l,u"),
)


def in_group(group: str) -> dict[str, Variable]:
    """The variables of one group of a run file, by name, in registry order.

    Parameters
    ----------
    group : str
        One of :data:`GROUPS`.

    Returns
    -------
    dict of str to Variable
    """
    return {v.name: v for v in VARIABLES if v.group == group}


#: The time series at the file's root, ``time`` excluded (it is their dimension scale).
SERIES = {name: v for name, v in in_group("").items() if name != "time"}
#: Lemma 3 along the run (group ``/stability``, E18).
STABILITY = in_group("stability")
#: One row per touchdown (group ``/steps``).
STEPS = in_group("steps")
#: The design (group ``/design``).
DESIGN = in_group("design")

#: The kernel's record buffers, in order: the series and Lemma 3's, one row per stored sample.
RECORDED = tuple(v for v in VARIABLES if v.source == "kernel" and v.dims[:1] == ("time",))
#: The kernel's touchdown buffers, in order.
STEP_RECORDED = tuple(v for v in VARIABLES if v.source == "kernel" and v.group == "steps")


def record_index(name: str, group: str = "") -> int:
    """Position of a stored series among the kernel's record buffers (:data:`RECORDED`).

    Parameters
    ----------
    name : str
        The series' name.
    group : str, optional
        Its group: ``""`` (the root) or ``"stability"``.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        When the kernel records no such series.
    """
    return [(v.group, v.name) for v in RECORDED].index((group, name))


def step_index(name: str) -> int:
    """Position of a touchdown column among the kernel's step buffers (:data:`STEP_RECORDED`).

    Parameters
    ----------
    name : str
        The column's name in ``/steps``.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        When the kernel records no such column.
    """
    return [v.name for v in STEP_RECORDED].index(name)


class Slots:
    """Named, consecutive slots of a flat float array, laid out in the order given.

    Parameters
    ----------
    **widths : int
        Each slot's name and width (values), in order.

    Examples
    --------
    >>> layout = Slots(y=6, time=1, plan=21)
    >>> layout.offsets()
    (0, 6, 7)
    >>> layout.size, layout.width("plan"), layout.slice("time")
    (28, 21, slice(6, 7, None))
    """

    def __init__(self, **widths: int):
        if any(int(w) != w or w < 1 for w in widths.values()):
            raise ValueError(f"slot widths must be positive integers: {widths}")
        self._widths = dict(widths)
        self._offsets: dict[str, int] = {}
        at = 0
        for name, width in widths.items():
            self._offsets[name] = at
            at += width
        #: Slots in all: the length of the array.
        self.size = at

    def offsets(self) -> tuple[int, ...]:
        """Each slot's first index, in layout order (to unpack into the kernel's constants)."""
        return tuple(self._offsets.values())

    def names(self) -> tuple[str, ...]:
        """The slot names, in layout order."""
        return tuple(self._offsets)

    def offset(self, name: str) -> int:
        """First index of a slot.

        Parameters
        ----------
        name : str
            The slot's name.

        Returns
        -------
        int
        """
        return self._offsets[name]

    def width(self, name: str) -> int:
        """Width of a slot.

        Parameters
        ----------
        name : str
            The slot's name.

        Returns
        -------
        int
        """
        return self._widths[name]

    def slice(self, name: str) -> slice:
        """The indices of a slot in the array.

        Parameters
        ----------
        name : str
            The slot's name.

        Returns
        -------
        slice
        """
        return slice(self._offsets[name], self._offsets[name] + self._widths[name])
