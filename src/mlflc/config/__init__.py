"""Experiment files: pydantic models, loading, dotted overrides and readable errors.

==============  ==================================================================
``types``       limits, error types, validated field types, the ``Section`` base
``sections``    robot (motors, sensors), gait, controller, simulation, metrics,
                disturbances, ensemble, expectations
``experiment``  the experiment, reading it from a file with overrides, error text
==============  ==================================================================

An experiment is one YAML file::

    name: fig09_small_error
    robot: {m2: 49.0}                       # Table 1 and the E2 defaults
    gait:
      omega: 3.094                          # or "model" for the value of E2
      schedule:                             # each step uses the segment in force when it starts
        - {from: 0.0, theta_m_deg: 30, T_m: 0.5}
    controller:
      poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"]   # or scaling_factors: 3 x 6
      normalization: 62.8
      gains: [1500, 1000, 1500]             # de-normalized scaling factors G_u, N·m
      actuation: decoupled                  # or paper (E5)
    simulation: {duration: 10, dt: 1.0e-4, control_period: 1.0e-3, impact: none}
    disturbances:
      - {type: touchdown_force, mass_kg: 3}

Every error becomes one :class:`ConfigError` whose text names the file, the field path and
what was expected, e.g. ``varying.yaml: gait.schedule[1].T_m: must be > 0``; a message has at
most :data:`MAX_MESSAGE_LINES` lines and quotes at most 80 characters of a bad value
(:func:`mlflc.rawdata.short_repr`).

Validation rules every section follows (new sections: subclass :class:`Section`, use the
annotated types below, raise :class:`FieldError` from a model validator):

* every float is finite (:data:`Finite` and its variants) unless its field says otherwise;
* a boolean or a string is never a number (pydantic's strict mode); whole numbers are ints
  (:data:`Integer`, :data:`Count`); poles may be text such as ``"-6+5j"`` (:data:`Pole`);
* what would allocate or run without bound is refused with the numbers (:data:`MAX_STEPS`,
  :data:`MAX_STORED_SAMPLES`, :data:`MAX_LABELS`, :data:`MIN_DT`, :data:`MAX_TEXT_LENGTH`);
* files and override values are read by :mod:`mlflc.rawdata` (:func:`read_yaml`):
  regular files of bounded size, no duplicate keys, bounded alias expansion and nesting,
  and YAML 1.2 floats such as ``1e-4`` (YAML 1.1 reads them as text).
"""

from __future__ import annotations

from ..rawdata import parse_key, set_path
from .experiment import (
    Experiment,
    apply_overrides,
    derive_experiment,
    experiment_from_data,
    format_validation_error,
    load_config,
    numeric_value,
    read_yaml,
)
from .sections import (
    DISTURBANCE_TYPES,
    Controller,
    Ensemble,
    Expectation,
    Gait,
    Ground,
    Metrics,
    Motors,
    RobotParameters,
    ScheduleSegment,
    Sensors,
    Simulation,
    Variation,
)
from .types import (
    MAX_LABELS,
    MAX_MEMBERS,
    MAX_MESSAGE_LINES,
    MAX_STEPS,
    MAX_STORED_SAMPLES,
    MAX_TEXT_LENGTH,
    MIN_DT,
    NAME_PATTERN,
    ConfigError,
    Count,
    FieldError,
    Finite,
    Integer,
    Name,
    NonNegativeFinite,
    Pole,
    PositiveFinite,
    Section,
    Text,
)

__all__ = [
    "DISTURBANCE_TYPES",
    "MAX_LABELS",
    "MAX_MEMBERS",
    "MAX_MESSAGE_LINES",
    "MAX_STEPS",
    "MAX_STORED_SAMPLES",
    "MAX_TEXT_LENGTH",
    "MIN_DT",
    "NAME_PATTERN",
    "ConfigError",
    "Controller",
    "Count",
    "Ensemble",
    "Expectation",
    "Experiment",
    "FieldError",
    "Finite",
    "Gait",
    "Ground",
    "Integer",
    "Metrics",
    "Motors",
    "Name",
    "NonNegativeFinite",
    "Pole",
    "PositiveFinite",
    "RobotParameters",
    "ScheduleSegment",
    "Section",
    "Sensors",
    "Simulation",
    "Text",
    "Variation",
    "apply_overrides",
    "derive_experiment",
    "experiment_from_data",
    "format_validation_error",
    "load_config",
    "numeric_value",
    "parse_key",
    "read_yaml",
    "set_path",
]
