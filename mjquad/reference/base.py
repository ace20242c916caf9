"""The reference interface (:class:`Reference`: position, velocity and acceleration at a time,
and a preview ahead), sampling any reference at given times, the thesis' waypoint steps
(:class:`WaypointSchedule`) and the base of the smooth trajectories (:class:`Trajectory`).
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import numpy as np

__all__ = [
    "PEAK_SEARCH_STEP_S",
    "PEAK_SEARCH_POINTS_PER_SEGMENT",
    "PEAK_SEARCH_CHUNK",
    "Reference",
    "sample",
    "WaypointSchedule",
    "Trajectory",
    "ramp_phase",
]


#: Grid step [s] on which a circle's or lemniscate's largest acceleration is searched
#: (:meth:`Trajectory.peak_acceleration_mps2`): their accelerations vary on the scale of the
#: start-up ramp and the period (seconds), so 5 ms resolves the peak to a few parts in 10⁴.
PEAK_SEARCH_STEP_S = 0.005


#: Points per segment on which a minimum-snap trajectory's largest acceleration is searched
#: (its acceleration is a degree-5 polynomial per segment: at most 4 extremes inside).
PEAK_SEARCH_POINTS_PER_SEGMENT = 200


#: Times sampled at once in the peak search: position, velocity and acceleration of 2^20 times
#: are 3 x 24 MiB, whatever the trajectory's length (a CSV trajectory of an hour at 1 kHz has
#: 72 M search times: 5 GiB if sampled at once).
PEAK_SEARCH_CHUNK = 1 << 20


class Reference(abc.ABC):
    """A reference trajectory for one vehicle."""

    #: Name of the kind (``metrics.json``: ``reference_kind``).
    kind: ClassVar[str] = "reference"
    #: True when :meth:`velocity` and :meth:`acceleration` are the time derivatives of
    #: :meth:`position` (a smooth trajectory): controllers feed them forward. False for a
    #: piecewise-constant schedule (their derivatives are zero between the steps) and for a
    #: reference that only extrapolates (a formation's virtual point).
    feed_forward: ClassVar[bool] = False
    #: True when the reference is placed from the vehicles' measured states: the simulator then
    #: calls :meth:`update` at every tick before the controllers, and a plot takes its values
    #: from the log (``Log.ref``) rather than from :meth:`position`, which only extrapolates.
    follows_states: ClassVar[bool] = False

    def update(self, t: float, states) -> None:
        """Place the reference at time ``t`` [s] from ``states`` (vehicle name →
        :class:`~mjquad.dynamics.plant.VehicleState`); called only when :attr:`follows_states`.
        """
        return None  # a reference of time alone has nothing to place

    @abc.abstractmethod
    def position(self, t: float) -> np.ndarray:
        """Reference position r(t) [m], shape (3,)."""

    def velocity(self, t: float) -> np.ndarray:
        """Reference velocity [m/s] (feed-forward); zero for a piecewise-constant schedule."""
        return np.zeros(3)

    def acceleration(self, t: float) -> np.ndarray:
        """Reference acceleration [m/s²] (feed-forward); zero for a piecewise-constant schedule."""
        return np.zeros(3)

    def yaw(self, t: float) -> float:
        """Reference yaw ψ_d [rad]."""
        return 0.0

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r(t) [m], ṙ(t) [m/s], r̈(t) [m/s²]), each shape (3,)."""
        return self.position(t), self.velocity(t), self.acceleration(t)

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions [m], velocities [m/s], accelerations [m/s²]) at ``times`` [s], each (N, 3)."""
        ts = np.asarray(times, dtype=float).reshape(-1)
        out = [self.state(float(t)) for t in ts]
        if not out:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))
        p, v, a = (np.array([o[j] for o in out], dtype=float).reshape(-1, 3) for j in range(3))
        return p, v, a

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        """r(t + i·dt) for i = 1…n, shape (n, 3) [m]: the future the controller may use."""
        return np.array([self.position(t + i * dt) for i in range(1, n + 1)])

    def preview_states(self, t: float, dt: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r, ṙ, r̈) at t + i·dt for i = 1…n, each (n, 3)."""
        return self.sample(t + dt * np.arange(1, n + 1))

    def preview_velocity(self, t: float, dt: float, n: int) -> np.ndarray:
        """ṙ(t + i·dt) for i = 1…n, shape (n, 3) [m/s]."""
        return self.preview_states(t, dt, n)[1]

    def preview_acceleration(self, t: float, dt: float, n: int) -> np.ndarray:
        """r̈(t + i·dt) for i = 1…n, shape (n, 3) [m/s²]."""
        return self.preview_states(t, dt, n)[2]


def sample(ref: Reference, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Any reference sampled at ``times`` [s] (e.g. a log's ``t``): (pos [m], vel [m/s],
    acc [m/s²]), each (N, 3). A formation's virtual point is only known during a flight (it
    follows its target's measured state): use the log's ``ref`` for it.
    """
    return ref.sample(times)


class WaypointSchedule(Reference):
    """Each waypoint is the reference for ``dwell_s`` seconds, in order; then the last stays.

    Args:
        waypoints: (n, 3) [m].
        dwell_s: time each waypoint is active [s].
        yaw_rad: constant yaw reference [rad].
    """

    kind = "waypoints"

    def __init__(self, waypoints, dwell_s: float, yaw_rad: float = 0.0):
        self.waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        if len(self.waypoints) == 0:
            raise ValueError("a waypoint schedule needs at least one waypoint")
        self.dwell_s = float(dwell_s)
        self._yaw = float(yaw_rad)
        self._steps = np.zeros(0)  # 1, 2, ..., n: cached for preview()
        self._held: dict[tuple[int, int], np.ndarray] = {}  # (waypoint, n) -> n copies of it, read-only

    def index(self, t: float) -> int:
        """Index of the waypoint active at time t [s]."""
        i = int(math.floor(t / self.dwell_s + 1e-9))
        return min(max(i, 0), len(self.waypoints) - 1)

    def position(self, t: float) -> np.ndarray:
        return self.waypoints[self.index(t)].copy()

    def yaw(self, t: float) -> float:
        return self._yaw

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        """As :meth:`Reference.preview`; while one waypoint covers the whole preview (most ticks)
        a cached read-only array of it.

        The waypoint index is non-decreasing along the preview (each operation on the time
        rounds monotonically), so the first and last steps, computed with the same floating-point
        operations as the vector, decide whether every step has the same index.
        """
        last = len(self.waypoints) - 1
        first = min(int((t + dt) / self.dwell_s + 1e-9), last)  # dt·1.0 is dt
        if n > 0 and 0 <= first == min(int((t + dt * float(n)) / self.dwell_s + 1e-9), last):
            held = self._held.get((first, n))
            if held is None:
                held = self._held[first, n] = np.repeat(self.waypoints[first : first + 1], n, axis=0)
                held.flags.writeable = False
            return held
        if len(self._steps) < n:
            self._steps = np.arange(1, n + 1, dtype=float)
        idx = ((t + dt * self._steps[:n]) / self.dwell_s + 1e-9).astype(np.intp)
        np.minimum(idx, len(self.waypoints) - 1, out=idx)  # times are >= 0: no lower clip
        return self.waypoints[idx]

    def indices(self, times: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`index` over an array of times [s]."""
        return np.clip(np.floor(np.asarray(times) / self.dwell_s + 1e-9).astype(int), 0, len(self.waypoints) - 1)

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ts = np.asarray(times, dtype=float).reshape(-1)
        pos = self.waypoints[self.indices(ts)]
        return pos, np.zeros_like(pos), np.zeros_like(pos)


class Trajectory(Reference):
    """A smooth reference given by a vectorised evaluation (:meth:`sample`); the scalar
    accessors and the previews are built on it. Subclasses implement :meth:`sample` and
    :attr:`span_s`.
    """

    feed_forward = True

    @property
    @abc.abstractmethod
    def span_s(self) -> float:
        """Time [s] after which the trajectory holds still (its end) or repeats (one period
        after its start-up): its accelerations over [0, span_s] are all it ever has.
        """

    def position(self, t: float) -> np.ndarray:
        return self.sample(np.array([t]))[0][0]

    def velocity(self, t: float) -> np.ndarray:
        return self.sample(np.array([t]))[1][0]

    def acceleration(self, t: float) -> np.ndarray:
        return self.sample(np.array([t]))[2][0]

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, v, a = self.sample(np.array([t]))
        return p[0], v[0], a[0]

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        return self.sample(t + dt * np.arange(1, n + 1))[0]

    def peak_acceleration_mps2(self) -> tuple[float, float]:
        """Largest horizontal acceleration magnitude and largest |vertical acceleration| [m/s²]
        over the trajectory, searched at the times :meth:`_peak_times` gives (by default a grid
        of :data:`PEAK_SEARCH_STEP_S` over [0, span_s]).
        """
        times = self._peak_times()
        a_h = a_z = 0.0
        for i in range(0, len(times), PEAK_SEARCH_CHUNK):  # a long CSV trajectory: bounded memory
            a = self.sample(times[i:i + PEAK_SEARCH_CHUNK])[2]
            a_h = max(a_h, float(np.hypot(a[:, 0], a[:, 1]).max()))
            a_z = max(a_z, float(np.abs(a[:, 2]).max()))
        return a_h, a_z

    def _peak_times(self) -> np.ndarray:
        return np.arange(0.0, self.span_s + PEAK_SEARCH_STEP_S, PEAK_SEARCH_STEP_S)


def ramp_phase(t: np.ndarray, ramp_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start-up time warp σ(t) [s] and its derivatives σ̇ [-], σ̈ [1/s] for ``ramp_s`` ≥ 0.

    σ̇ rises from 0 to 1 over [0, ramp_s] as the smoothstep 3τ² − 2τ³ (τ = t/ramp_s), so a
    curve flown at σ(t) starts at rest and reaches its speed with continuous velocity and
    acceleration (σ̈ is 0 at both ends of the ramp); after it σ = t − ramp_s/2. Before t = 0,
    σ = 0 (the trajectory waits at its start). ``ramp_s`` = 0: σ = t (no start-up).
    """
    t = np.maximum(np.asarray(t, dtype=float), 0.0)
    if ramp_s <= 0.0:
        return t, np.ones_like(t), np.zeros_like(t)
    tau = np.minimum(t / ramp_s, 1.0)
    inside = t < ramp_s
    s = np.where(inside, ramp_s * (tau**3 - 0.5 * tau**4), t - 0.5 * ramp_s)
    ds = np.where(inside, 3.0 * tau**2 - 2.0 * tau**3, 1.0)
    dds = np.where(inside, (6.0 * tau - 6.0 * tau**2) / ramp_s, 0.0)
    return s, ds, dds
