"""The reference signals a vehicle follows: waypoint schedules, trajectories (circle, lemniscate,
minimum snap, CSV), and a formation follower's virtual point. Every reference gives position,
velocity and acceleration at a time and a preview ahead (:class:`Reference`).
"""

from mjquad.reference.base import Reference, Trajectory, WaypointSchedule, sample
from mjquad.reference.formation import VirtualPointReference
from mjquad.reference.trajectories import Circle, CsvTrajectory, Lemniscate, MinimumSnap, read_csv_trajectory, reference_for

__all__ = [
    "Circle", "CsvTrajectory", "Lemniscate", "MinimumSnap", "Reference", "Trajectory", "VirtualPointReference", "WaypointSchedule",
    "read_csv_trajectory", "reference_for", "sample",
]
