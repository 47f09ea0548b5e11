"""The vocabulary every module shares: how a run ended, and the names of the links and motors.

``RunStatus`` is one enum for single runs and for the rows of a sweep file (which adds
``pending``, ``error`` and ``invalid`` for designs that have not run, raised, or do not
validate). The compiled kernel returns its integer value.
"""

from __future__ import annotations

from enum import IntEnum


class RunStatus(IntEnum):
    """How a run (or a sweep row) ended; the integer is what files store."""

    PENDING = -1
    COMPLETED = 0
    FELL = 1
    DIVERGED = 2
    ERROR = 3
    INVALID = 4

    @property
    def label(self) -> str:
        """Lower-case name, as printed and stored in text attributes."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> RunStatus:
        """The status whose label (its name in lower case, as files store it) is ``label``.

        Parameters
        ----------
        label : str
            A status label such as ``"completed"``; case does not matter.

        Returns
        -------
        RunStatus
            The status.

        Raises
        ------
        KeyError
            For an unknown label.
        """
        return cls[label.upper()]


#: What each status means, in the words files and ``--help`` use.
STATUS_MEANINGS = {
    RunStatus.PENDING: "not run yet",
    RunStatus.COMPLETED: "walked the whole duration",
    RunStatus.FELL: "hip too low or a link past the fall angle",
    RunStatus.DIVERGED: "non-finite state",
    RunStatus.ERROR: "the design raised",
    RunStatus.INVALID: "its settings do not validate together",
}

#: Statuses of a sweep row that count as failed designs. A fall is a result, not a failure.
FAILED_STATUSES = (RunStatus.DIVERGED, RunStatus.ERROR, RunStatus.INVALID)

#: The three links, in the order of every per-link series and metric (current support frame).
LINKS = ("stance", "torso", "swing")

#: The three motors, in the order of every torque series and metric: T1 between ground and
#: stance leg, T2 between stance leg and torso, T3 between torso and swing leg (E1).
MOTORS = ("ankle", "hip_torso", "hip_swing")
