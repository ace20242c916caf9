"""Where a flight stands (:class:`Status`, and the run's exit status it gives), where a vehicle may
be (:class:`ArenaLimits`), and the command that bypasses the mixer (:class:`RotorThrusts`,
defined with the controller interface in :mod:`mjquad.control.base`: a controller may return one).
"""

from __future__ import annotations

import dataclasses
import enum

from mjquad.control.base import RotorThrusts
from mjquad.errors import ExitStatus
from mjquad.scenario.limits import ARENA_HALF_EXTENT_M

__all__ = [
    "ArenaLimits",
    "Status",
    "RotorThrusts",
    "DEFAULT_ARENA_LIMITS",
]


@dataclasses.dataclass(frozen=True)
class ArenaLimits:
    """Where a vehicle may be [m]; leaving this box counts as divergence.

    The horizontal limit is the floor's half-extent (assets/arena.xml); the floor is at z = 0,
    so z below ``z_min_m`` means the vehicle went through it.
    """

    half_extent_m: float = ARENA_HALF_EXTENT_M
    z_min_m: float = -0.5
    z_max_m: float = 10.0


class Status(enum.Enum):
    """Where a :class:`Simulation` stands (see :attr:`Simulation.status`).

    ``RUNNING`` and ``COLLIDED`` may be stepped on; the others end the flight (:attr:`done`).
    ``COLLIDED``: a vehicle touched the floor, an obstacle or another vehicle (a contact event of
    the log) and the flight goes on, as in ``mjquad run``, where contacts are counted, not stops.
    ``LEFT_ARENA`` and ``DIVERGED`` (a MuJoCo warning, a non-finite state) are both
    :attr:`ExitStatus.DIVERGED <mjquad.errors.ExitStatus.DIVERGED>` in the log and metrics.
    """

    RUNNING = "running"
    COLLIDED = "collided"
    COMPLETED = "completed"
    LEFT_ARENA = "left_arena"
    DIVERGED = "diverged"
    CONTROLLER_FAILED = "controller_failed"
    INTERRUPTED = "interrupted"

    @property
    def done(self) -> bool:
        """True when the flight is over (no more steps)."""
        return self not in (Status.RUNNING, Status.COLLIDED)

    @property
    def exit_status(self) -> ExitStatus:
        """The run's exit status this state gives (the log's and ``metrics.json``'s): the one
        mapping between the two vocabularies. A flight still running, or running with contacts,
        has not failed: ``completed`` (what it will be if nothing else happens).
        """
        return _EXIT_STATUS[self]


_EXIT_STATUS = {
    Status.RUNNING: ExitStatus.COMPLETED,
    Status.COLLIDED: ExitStatus.COMPLETED,
    Status.COMPLETED: ExitStatus.COMPLETED,
    Status.LEFT_ARENA: ExitStatus.DIVERGED,
    Status.DIVERGED: ExitStatus.DIVERGED,
    Status.CONTROLLER_FAILED: ExitStatus.CONTROLLER_FAILED,
    Status.INTERRUPTED: ExitStatus.INTERRUPTED,
}


#: The arena's limits by default (the floor's half-extent, the floor, 10 m up).
DEFAULT_ARENA_LIMITS = ArenaLimits()
