"""References: what each controller is asked to track, known ahead of time.

The reference is time-scheduled, so every controller sees the same r(t), and a controller
may read it ahead (an MPC needs the preview r(k+i|k)). Positions in metres, world frame;
velocities in m/s, accelerations in m/s², yaw in radians, times in seconds.

Kinds (``kind``; the scenario's ``[[vehicles]]`` entry chooses one, see docs/trajectories.md):

- ``waypoints`` (:class:`WaypointSchedule`): each waypoint is the reference for ``dwell_s``, a
  piecewise-constant r(t) whose velocity and acceleration are zero;
- ``min-snap`` (:class:`MinimumSnap`): a piecewise polynomial through the start and the
  waypoints, starting and ending at rest;
- ``circle`` (:class:`Circle`), ``lemniscate`` (:class:`Lemniscate`): closed curves at constant
  altitude, periodic in time;
- ``csv`` (:class:`CsvTrajectory`): samples ``t, x, y, z[, yaw]`` from a file, interpolated
  by a cubic spline.

Every reference gives r(t), ṙ(t), r̈(t) and ψ_d(t) at any time t, and vectorised previews of
them (:meth:`Reference.preview`, :meth:`Reference.preview_states`, :func:`sample`). A smooth
trajectory sets :attr:`Reference.feed_forward`: its velocity and acceleration are the time
derivatives of its position, and the controllers feed them forward; a piecewise-constant
schedule does not, and the controllers then do exactly what they did without feed-forward.
"""

from __future__ import annotations

import array
import math
import os
import stat
from pathlib import Path

import numpy as np

from mjquad.errors import ConfigError
from mjquad.files import input_file_size
from mjquad.reference.base import PEAK_SEARCH_POINTS_PER_SEGMENT, Reference, Trajectory, WaypointSchedule, ramp_phase
from mjquad.scenario.limits import MAX_TRAJECTORY_FILE_BYTES, MAX_TRAJECTORY_ROWS

__all__ = [
    "Circle",
    "Lemniscate",
    "MIN_SNAP_DEGREE",
    "MIN_SNAP_END_DERIVATIVES",
    "MinimumSnap",
    "CSV_SPLINE_DEGREE",
    "CSV_PEAK_POINTS_PER_INTERVAL",
    "CsvTrajectory",
    "read_csv_trajectory",
    "min_snap_segment_times",
    "reference_for",
]




class Circle(Trajectory):
    """A horizontal circle at constant speed: r = c + R·(cos φ, sin φ), z = altitude, with
    φ = φ₀ ± (v/R)·σ(t) (+ counter-clockwise seen from above) and σ the start-up ramp
    (:func:`ramp_phase`). Its acceleration is v²/R towards the centre once at speed.

    Args:
        center_m: (x, y) of the centre [m].
        radius_m: R [m] > 0.
        speed_mps: v [m/s] > 0.
        altitude_m: z [m].
        direction: ``"ccw"`` or ``"cw"`` (seen from above).
        phase_deg: φ₀, where on the circle it starts [deg] (0: at +x from the centre).
        ramp_s: start-up time [s] over which the speed rises from 0 to v (0: none).
    """

    kind = "circle"

    def __init__(self, center_m, radius_m: float, speed_mps: float, altitude_m: float, direction: str = "ccw",
                 phase_deg: float = 0.0, ramp_s: float = 0.0):
        self.center = np.asarray(center_m, dtype=float).reshape(2)
        self.radius_m, self.speed_mps, self.altitude_m = float(radius_m), float(speed_mps), float(altitude_m)
        self.sign = 1.0 if direction == "ccw" else -1.0
        self.phase_rad = math.radians(phase_deg)
        self.ramp_s = float(ramp_s)

    @property
    def span_s(self) -> float:
        return self.ramp_s + 2.0 * math.pi * self.radius_m / self.speed_mps

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = ramp_phase(np.asarray(times, dtype=float).reshape(-1), self.ramp_s)
        w = self.sign * self.speed_mps / self.radius_m  # [rad/s] once at speed
        phi = self.phase_rad + w * s
        dphi, ddphi = w * ds, w * dds
        c, sn = np.cos(phi), np.sin(phi)
        R = self.radius_m
        n = len(phi)
        pos = np.empty((n, 3))
        vel = np.zeros((n, 3))
        acc = np.zeros((n, 3))
        pos[:, 0] = self.center[0] + R * c
        pos[:, 1] = self.center[1] + R * sn
        pos[:, 2] = self.altitude_m
        vel[:, 0] = -R * sn * dphi
        vel[:, 1] = R * c * dphi
        acc[:, 0] = -R * (c * dphi**2 + sn * ddphi)
        acc[:, 1] = R * (-sn * dphi**2 + c * ddphi)
        return pos, vel, acc


class Lemniscate(Trajectory):
    """A figure-eight, the lemniscate of Gerono at constant altitude.

        x = c_x + a·sin φ,   y = c_y + (a/2)·sin 2φ,   φ = 2π·σ(t)/period

    (it spans 2a along x and a along y, crossing itself at the centre, where it starts, heading
    along (+1, +1)/√2), with σ the start-up ramp (:func:`ramp_phase`).

    Args:
        center_m: (c_x, c_y) [m].
        size_m: a, the half-length along x [m] > 0.
        period_s: time of one figure-eight [s] > 0.
        altitude_m: z [m].
        ramp_s: start-up time [s] (0: none).
    """

    kind = "lemniscate"

    def __init__(self, center_m, size_m: float, period_s: float, altitude_m: float, ramp_s: float = 0.0):
        self.center = np.asarray(center_m, dtype=float).reshape(2)
        self.size_m, self.period_s, self.altitude_m = float(size_m), float(period_s), float(altitude_m)
        self.ramp_s = float(ramp_s)

    @property
    def span_s(self) -> float:
        return self.ramp_s + self.period_s

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = ramp_phase(np.asarray(times, dtype=float).reshape(-1), self.ramp_s)
        w = 2.0 * math.pi / self.period_s
        phi, dphi, ddphi = w * s, w * ds, w * dds
        a = self.size_m
        s1, c1, s2, c2 = np.sin(phi), np.cos(phi), np.sin(2.0 * phi), np.cos(2.0 * phi)
        n = len(phi)
        pos = np.empty((n, 3))
        vel = np.zeros((n, 3))
        acc = np.zeros((n, 3))
        pos[:, 0] = self.center[0] + a * s1
        pos[:, 1] = self.center[1] + 0.5 * a * s2
        pos[:, 2] = self.altitude_m
        vel[:, 0] = a * c1 * dphi
        vel[:, 1] = a * c2 * dphi
        acc[:, 0] = -a * s1 * dphi**2 + a * c1 * ddphi
        acc[:, 1] = -2.0 * a * s2 * dphi**2 + a * c2 * ddphi
        return pos, vel, acc


#: Polynomial degree of a minimum-snap segment: minimising ∫‖d⁴r/dt⁴‖² gives d⁸r/dt⁸ = 0.
MIN_SNAP_DEGREE = 7


#: Derivatives (1st to 3rd: velocity, acceleration, jerk) that are zero at both ends (at rest).
MIN_SNAP_END_DERIVATIVES = 3


class MinimumSnap(Trajectory):
    """The minimum-snap piecewise polynomial through ``knots`` (the start, then the waypoints),
    one polynomial of degree 7 per segment, starting and ending at rest.

    It minimises ∫‖d⁴r/dt⁴‖² dt (snap: through the flatness of the quadrotor, the second
    derivative of the tilt, i.e. the angular acceleration the controllers command) with the
    positions fixed at the knot times and velocity, acceleration and jerk zero at both ends.
    Its Euler–Lagrange condition is d⁸r/dt⁸ = 0 on each segment, with every derivative up to
    the 6th continuous across an interior knot (where only the position is fixed). That gives
    8 conditions per segment: 2 positions, 6 continuity conditions per interior knot and 3 + 3
    end conditions, 8N for N segments, one linear system solved once for x, y and z together
    (in each segment's normalised time τ = (t − t_i)/T_i ∈ [0, 1], which keeps it well
    conditioned). Before t = 0 it waits at the start, after the last knot it holds it.

    Args:
        knots: (N + 1, 3) [m], N ≥ 1.
        segment_times_s: (N,) duration of each segment [s] > 0.
    """

    kind = "min-snap"

    def __init__(self, knots, segment_times_s):
        P = np.asarray(knots, dtype=float).reshape(-1, 3)
        T = np.asarray(segment_times_s, dtype=float).reshape(-1)
        if len(P) < 2 or len(T) != len(P) - 1 or not (T > 0).all():
            raise ValueError("a minimum-snap trajectory needs N + 1 knots and N positive segment times")
        self.knots, self.segment_times_s = P, T
        self.knot_times_s = np.concatenate([[0.0], np.cumsum(T)])
        self.coeffs = self._solve(P, T)  # (N, 8, 3): c[i, k] multiplies τ^k

    @staticmethod
    def _solve(P: np.ndarray, T: np.ndarray) -> np.ndarray:
        N, d = len(T), MIN_SNAP_DEGREE + 1
        A = np.zeros((d * N, d * N))
        b = np.zeros((d * N, 3))
        k = np.arange(d)

        def deriv_row(r: int, tau: float) -> np.ndarray:
            """d^r/dτ^r of (1, τ, …, τ⁷) at τ (0 or 1)."""
            coef = np.array([math.perm(int(j), r) if j >= r else 0 for j in k], dtype=float)
            return coef if tau == 1.0 else coef * (k == r)  # τ = 1: every power is 1; τ = 0: only τ^0

        row = 0
        for i in range(N):
            cols = slice(d * i, d * (i + 1))
            A[row, cols] = deriv_row(0, 0.0)
            b[row] = P[i]
            A[row + 1, cols] = deriv_row(0, 1.0)
            b[row + 1] = P[i + 1]
            row += 2
        for r in range(1, MIN_SNAP_END_DERIVATIVES + 1):  # at rest at both ends
            A[row, 0:d] = deriv_row(r, 0.0)
            A[row + 1, d * (N - 1):] = deriv_row(r, 1.0)
            row += 2
        for i in range(N - 1):  # d^r/dt^r continuous, r = 1..6: T_i^-r p_i^(r)(1) = T_{i+1}^-r p_{i+1}^(r)(0)
            for r in range(1, 2 * MIN_SNAP_END_DERIVATIVES + 1):
                A[row, d * i: d * (i + 1)] = deriv_row(r, 1.0)
                A[row, d * (i + 1): d * (i + 2)] = -((T[i] / T[i + 1]) ** r) * deriv_row(r, 0.0)
                row += 1
        assert row == d * N
        return np.linalg.solve(A, b).reshape(N, d, 3)

    @property
    def span_s(self) -> float:
        return float(self.knot_times_s[-1])

    def _peak_times(self) -> np.ndarray:
        tk = self.knot_times_s
        u = np.linspace(0.0, 1.0, PEAK_SEARCH_POINTS_PER_SEGMENT + 1)
        return (tk[:-1, None] + self.segment_times_s[:, None] * u[None, :]).ravel()

    def _locate(self, times) -> tuple:
        """The segment of each time: (times, segment durations T_i [s], normalised times τ,
        coefficients (n, 8, 3), times outside [0, span_s]), computed once for every order asked.
        """
        ts = np.asarray(times, dtype=float).reshape(-1)
        tk = self.knot_times_s
        tc = np.clip(ts, 0.0, tk[-1])
        i = np.clip(np.searchsorted(tk, tc, side="right") - 1, 0, len(self.segment_times_s) - 1)
        Ti = self.segment_times_s[i]
        return ts, Ti, (tc - tk[i]) / Ti, self.coeffs[i], (ts < 0.0) | (ts > tk[-1])

    @staticmethod
    def _evaluate(located: tuple, order: int) -> np.ndarray:
        """d^order r/dt^order at the times of :meth:`_locate` [m/s^order], (n, 3)."""
        ts, Ti, tau, c, outside = located
        out = np.zeros((len(ts), 3))
        for j in range(MIN_SNAP_DEGREE, order - 1, -1):  # Horner on the order-th derivative's coefficients
            out = out * tau[:, None] + math.perm(j, order) * c[:, j, :]
        out /= (Ti ** order)[:, None]
        if order >= 1:
            out[outside] = 0.0
        return out

    def derivative(self, times, order: int) -> np.ndarray:
        """d^order r/dt^order at ``times`` [m/s^order], (N, 3); zero outside [0, span_s] for order ≥ 1."""
        return self._evaluate(self._locate(times), order)

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        loc = self._locate(times)
        return self._evaluate(loc, 0), self._evaluate(loc, 1), self._evaluate(loc, 2)

    def position(self, t: float) -> np.ndarray:
        return self.derivative(np.array([t]), 0)[0]

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        return self.derivative(t + dt * np.arange(1, n + 1), 0)


#: Degree of the spline through a CSV file's samples: quintic, so that velocity and
#: acceleration can both be zero at the first and the last sample (the reference is at rest
#: while it waits there) and the acceleration stays continuous everywhere (C⁴ inside).
CSV_SPLINE_DEGREE = 5


#: Points per sample interval on which a CSV trajectory's largest acceleration is searched (a
#: quintic's acceleration is a cubic per interval: at most 2 extremes inside).
CSV_PEAK_POINTS_PER_INTERVAL = 20


class CsvTrajectory(Trajectory):
    """Samples (t, x, y, z[, ψ]) interpolated by a quintic spline through every sample with
    zero velocity and acceleration at the first and the last one
    (``scipy.interpolate.make_interp_spline``, k = 5): position, velocity and acceleration are
    continuous, also where the reference waits at the first sample before its time and holds
    the last one after it. The yaw column, when given, is unwrapped and interpolated the same way.

    Args:
        t_s: (n,) strictly increasing sample times [s] ≥ 0, n ≥ 2.
        pos_m: (n, 3) positions [m].
        yaw_rad: (n,) yaw [rad], or None for ψ_d = 0.
    """

    kind = "csv"

    def __init__(self, t_s, pos_m, yaw_rad=None):
        from scipy.interpolate import make_interp_spline

        self.t_s = np.asarray(t_s, dtype=float).reshape(-1)
        self.pos_m = np.asarray(pos_m, dtype=float).reshape(-1, 3)
        z3 = np.zeros(3)
        at_rest = ([(1, z3), (2, z3)], [(1, z3), (2, z3)])
        self._spline = make_interp_spline(self.t_s, self.pos_m, k=CSV_SPLINE_DEGREE, bc_type=at_rest)
        self._yaw = None
        if yaw_rad is not None:
            self._yaw = make_interp_spline(self.t_s, np.unwrap(np.asarray(yaw_rad, dtype=float)), k=CSV_SPLINE_DEGREE,
                                           bc_type=([(1, 0.0), (2, 0.0)], [(1, 0.0), (2, 0.0)]))

    @property
    def span_s(self) -> float:
        return float(self.t_s[-1])

    def _peak_times(self) -> np.ndarray:
        u = np.linspace(0.0, 1.0, CSV_PEAK_POINTS_PER_INTERVAL + 1)
        return (self.t_s[:-1, None] + np.diff(self.t_s)[:, None] * u[None, :]).ravel()

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ts = np.asarray(times, dtype=float).reshape(-1)
        t0, t1 = self.t_s[0], self.t_s[-1]
        tc = np.clip(ts, t0, t1)
        sp = self._spline
        pos, vel, acc = sp(tc), sp(tc, 1), sp(tc, 2)
        still = (ts < t0) | (ts > t1)
        vel[still] = 0.0
        acc[still] = 0.0
        return pos, vel, acc

    def yaw(self, t: float) -> float:
        if self._yaw is None:
            return 0.0
        return float(self._yaw(min(max(t, self.t_s[0]), self.t_s[-1])))


def read_csv_trajectory(path, field: str) -> CsvTrajectory:
    """A :class:`CsvTrajectory` from a file of rows ``t, x, y, z[, yaw]`` [s, m, m, m, rad]
    (comma-separated; lines starting with ``#`` and one header line of column names are
    skipped). Every problem is a one-line :class:`~mjquad.errors.ConfigError` naming ``field``.

    The file must be a regular file of at most :data:`~mjquad.scenario.limits.MAX_TRAJECTORY_FILE_BYTES`,
    checked before it is opened, with at most :data:`~mjquad.scenario.limits.MAX_TRAJECTORY_ROWS`
    samples, counted as it is read: it is read line by line into one array of floats (8 bytes
    per number), never whole into memory.
    """
    p = Path(path)
    flat = array.array("d")
    ncol = 0
    try:
        input_file_size(p, field, what="a CSV trajectory file", max_bytes=MAX_TRAJECTORY_FILE_BYTES,
                        limit="MAX_TRAJECTORY_FILE_BYTES")
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # a file swapped for a FIFO cannot block
        with open(fd, encoding="utf-8", newline=None) as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise ConfigError(field, f"{str(p)!r} is not a regular file (replaced while it was read); "
                                         "expected a CSV trajectory file")
            nbytes = 0
            for ln, line in enumerate(f, 1):
                nbytes += len(line)
                if nbytes > MAX_TRAJECTORY_FILE_BYTES:  # it grew after the check
                    raise ConfigError(field, f"{str(p)!r} holds more than MAX_TRAJECTORY_FILE_BYTES = "
                                             f"{MAX_TRAJECTORY_FILE_BYTES >> 20} MiB; expected a CSV trajectory file of at most that size")
                s = line.strip()
                if not s or s.startswith("#"):
                    continue
                cells = [c.strip() for c in s.split(",")]
                try:
                    vals = [float(c) for c in cells]
                except ValueError:
                    if not ncol and all(c and not c[0].isdigit() for c in cells):
                        continue  # a header of column names
                    raise ConfigError(field, f"{p.name} line {ln}: expected numbers t, x, y, z[, yaw], got {s[:60]!r}") \
                        from None
                if len(vals) not in (4, 5):
                    raise ConfigError(field, f"{p.name} line {ln}: expected 4 or 5 columns (t, x, y, z[, yaw]), "
                                             f"got {len(vals)}")
                if ncol and len(vals) != ncol:
                    raise ConfigError(field, f"{p.name} line {ln}: expected {ncol} columns like the first row, "
                                             f"got {len(vals)}")
                if not all(math.isfinite(v) for v in vals):
                    raise ConfigError(field, f"{p.name} line {ln}: expected finite numbers, got {s[:60]!r}")
                ncol = len(vals)
                if len(flat) >= MAX_TRAJECTORY_ROWS * ncol:
                    raise ConfigError(field, f"{p.name} line {ln}: more than MAX_TRAJECTORY_ROWS = {MAX_TRAJECTORY_ROWS} "
                                             "samples (an hour at 1 kHz is 3 600 000); expected fewer, e.g. resampled")
                flat.extend(vals)
    except OSError as e:
        raise ConfigError(field, f"cannot read the trajectory file {str(p)!r}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise ConfigError(field, f"{str(p)!r}: expected a UTF-8 CSV file") from None
    n = len(flat) // ncol if ncol else 0
    if n < 2:
        raise ConfigError(field, f"{p.name}: expected at least 2 samples, got {n}")
    a = np.frombuffer(flat, dtype=float).reshape(n, ncol)
    t = a[:, 0]
    if t[0] < 0.0:
        raise ConfigError(field, f"{p.name}: expected times >= 0 s, got {t[0]:g} s first")
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if len(bad):
        raise ConfigError(field, f"{p.name}: expected strictly increasing times, "
                                 f"got {t[bad[0]]:g} s then {t[bad[0] + 1]:g} s")
    return CsvTrajectory(t, a[:, 1:4], a[:, 4] if a.shape[1] == 5 else None)


def min_snap_segment_times(knots, speed_mps: float) -> np.ndarray:
    """Segment times [s] of a minimum-snap trajectory at a mean speed [m/s]: each segment's
    straight length over the speed (the curve's own length is a little longer, and it starts
    and ends at rest, so its peak speed is above the mean).
    """
    P = np.asarray(knots, dtype=float).reshape(-1, 3)
    return np.linalg.norm(np.diff(P, axis=0), axis=1) / float(speed_mps)


def reference_for(v, field: str = "vehicle") -> Reference:
    """The reference of a :class:`~mjquad.scenario.VehicleSpec` with its own reference (not a
    formation follower): its waypoint steps, or its trajectory (``field``, e.g.
    ``vehicles[0]``, names it in a :class:`~mjquad.errors.ConfigError`, e.g. for a CSV file
    that cannot be read).
    """
    tr = v.trajectory
    if tr is None:
        return WaypointSchedule(v.waypoints, v.dwell_s)
    if tr.kind == "min-snap":
        knots = [v.start, *v.waypoints]
        T = tr.segment_times_s if tr.segment_times_s is not None else min_snap_segment_times(knots, tr.speed_mps)
        return MinimumSnap(knots, T)
    if tr.kind == "circle":
        return Circle(tr.center_m, tr.radius_m, tr.speed_mps, tr.altitude_m, tr.direction, tr.phase_deg, tr.ramp_s)
    if tr.kind == "lemniscate":
        return Lemniscate(tr.center_m, tr.size_m, tr.period_s, tr.altitude_m, tr.ramp_s)
    if tr.kind == "csv":
        return read_csv_trajectory(tr.file, f"{field}.trajectory.file")
    raise ValueError(f"unknown trajectory kind {tr.kind!r}")
