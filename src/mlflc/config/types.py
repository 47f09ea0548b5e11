"""What every section of an experiment file is made of: the limits, the error types, the
validated field types and the :class:`Section` base (see :mod:`mlflc.config` for the rules)."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, AllowInfNan, BaseModel, BeforeValidator, ConfigDict, Field, PlainSerializer, Strict

from .. import design
from ..rawdata import clip

# ----------------------------------------------------------------------------- limits

#: Most RK4 steps of one run (duration / dt): hours of kernel time at the measured speed.
MAX_STEPS = 10**10
#: Most stored samples of one run (``Simulation.stored_samples``), each a row of every series.
MAX_STORED_SAMPLES = 10**8
#: Smallest RK4 step, s: the kernel's buffers hold about one simulated second of samples and
#: touchdowns, 1 / dt rows at record_every 1.
MIN_DT = 1e-6
#: Most fuzzy sets per FSC input: the rule table is labels² float64, 8 MB at 1001.
MAX_LABELS = 1001
#: Longest free text (a description), characters.
MAX_TEXT_LENGTH = 10_000
#: Most lines of one error message.
MAX_MESSAGE_LINES = 5
#: Most runs of one ensemble, or perturbed starts of one stability estimate: each is a walk.
MAX_MEMBERS = 100_000


class ConfigError(Exception):
    """An invalid experiment file or override; the message is meant for the user as is."""


class FieldError(ValueError):
    """An error a model validator finds in one field: ``path`` is relative to the model (``schedule[1].T_m``).

    Parameters
    ----------
    path : str
        The field, relative to the model that raises it.
    message : str
        What is wrong with it.
    """

    def __init__(self, path: str, message: str):
        super().__init__(message)
        self.path = path


# ----------------------------------------------------------------------------- field types

#: A finite float; NaN, ±inf, booleans and strings are refused.
Finite = Annotated[float, Strict(), AllowInfNan(False)]
PositiveFinite = Annotated[Finite, Field(gt=0)]
NonNegativeFinite = Annotated[Finite, Field(ge=0)]
#: A whole number given as an int (not a bool, a float such as 7.0, or a string).
Integer = Annotated[int, Strict()]
Count = Annotated[Integer, Field(ge=1)]
#: Free text of at most :data:`MAX_TEXT_LENGTH` characters.
Text = Annotated[str, Field(max_length=MAX_TEXT_LENGTH)]
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
#: A name for files and rows: letters, digits, '.', '_', '-'.
Name = Annotated[str, Field(pattern=NAME_PATTERN, max_length=100)]


def _finite_pole(z: complex) -> complex:
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ValueError(f"a pole must be finite, got {clip(design.format_pole(z))}")
    return z


#: A pole: a number, text such as ``"-6+5j"`` or an [re, im] pair; written back at full precision.
Pole = Annotated[
    complex, BeforeValidator(design.parse_pole), AfterValidator(_finite_pole), PlainSerializer(design.pole_text)
]


class Section(BaseModel):
    """Base of every section of an experiment file: unknown keys are errors, defaults are validated."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, validate_default=True)
