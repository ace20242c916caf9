"""References: what each controller is asked to track, known ahead of time.

The reference is time-scheduled, so every controller sees the same r(t), and a controller
may read it ahead (an MPC needs the preview r(k+i|k)). Positions in metres, world frame;
yaw in radians.
"""

from __future__ import annotations

import abc
import math

import numpy as np


class Reference(abc.ABC):
    """A reference trajectory for one vehicle."""

    @abc.abstractmethod
    def position(self, t: float) -> np.ndarray:
        """Reference position r(t) [m], shape (3,)."""

    def velocity(self, t: float) -> np.ndarray:
        """Reference velocity [m/s] (feed-forward); zero for a piecewise-constant schedule."""
        return np.zeros(3)

    def yaw(self, t: float) -> float:
        """Reference yaw ψ_d [rad]."""
        return 0.0

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        """r(t + i·dt) for i = 1…n, shape (n, 3) [m]: the future the controller may use."""
        return np.array([self.position(t + i * dt) for i in range(1, n + 1)])


class WaypointSchedule(Reference):
    """Each waypoint is the reference for ``dwell_s`` seconds, in order; then the last stays.

    Args:
        waypoints: (n, 3) [m].
        dwell_s: time each waypoint is active [s].
        yaw_rad: constant yaw reference [rad].
    """

    def __init__(self, waypoints, dwell_s: float, yaw_rad: float = 0.0):
        self.waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        if len(self.waypoints) == 0:
            raise ValueError("a waypoint schedule needs at least one waypoint")
        self.dwell_s = float(dwell_s)
        self._yaw = float(yaw_rad)
        self._steps = np.zeros(0)  # 1, 2, ..., n: cached for preview()

    def index(self, t: float) -> int:
        """Index of the waypoint active at time t [s]."""
        i = int(math.floor(t / self.dwell_s + 1e-9))
        return min(max(i, 0), len(self.waypoints) - 1)

    def position(self, t: float) -> np.ndarray:
        return self.waypoints[self.index(t)].copy()

    def yaw(self, t: float) -> float:
        return self._yaw

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        if len(self._steps) < n:
            self._steps = np.arange(1, n + 1, dtype=float)
        idx = ((t + dt * self._steps[:n]) / self.dwell_s + 1e-9).astype(np.intp)
        np.minimum(idx, len(self.waypoints) - 1, out=idx)  # times are >= 0: no lower clip
        return self.waypoints[idx]

    def indices(self, times: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`index` over an array of times [s]."""
        return np.clip(np.floor(np.asarray(times) / self.dwell_s + 1e-9).astype(int), 0, len(self.waypoints) - 1)
