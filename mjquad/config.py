"""Scenarios as data: frozen dataclasses, the TOML format, and validation.

A scenario says what is flown: vehicles with their start and waypoints, the obstacles, an
optional leader–follower formation, the run length and the rates. It holds no logic. The
TOML format (documented in README.md) maps one-to-one onto :class:`Scenario`:

- top level: ``name`` (optional), ``duration_s``, ``physics_dt_s``, ``control_dt_s``,
  ``reach_tolerance_m``;
- ``[[vehicles]]``: ``name``, ``start`` [m], ``waypoints`` [m], ``dwell_s`` [s],
  ``controller`` (optional: a name, a spec ``"mpc[horizon_s=1.5]"`` or a table
  ``{ name = "mpc", horizon_s = 1.5 }``; the parameters are checked against the controller's
  declaration when the run is prepared), ``vehicle`` (optional), ``trajectory`` (optional inline
  table, :class:`TrajectorySpec`: a minimum-snap curve through the waypoints, a circle, a
  lemniscate or a CSV file, instead of the waypoint steps);
- ``[[obstacles]]``: ``center`` [m], ``radius`` [m], ``height`` [m] (vertical cylinders on the floor);
- ``[formation]`` (optional): ``leader``, ``followers``, ``spacing_m``, ``targets`` (optional
  table follower → vehicle whose measured state places its virtual point; default the leader);
- ``[disturbances]`` (optional, all off by default): see :mod:`mjquad.scenario.disturbances`;
- ``seed_figures`` (optional table, controller name → number): the flight reproduces figures of
  the thesis' chapter 8, and this numbers them: ``{ pd = 1, "*" = 5 }`` titles the square's
  figures Fig. 8.1–8.4 when ``pd`` flies it and Fig. 8.5–8.8 for any other controller (``"*"``).
  A flight without it (every user's own) has plainly titled figures keyed by their file names
  (docs/figures.md).

Structural checks (keys, types, lengths, signs, rates) happen here and need nothing but the
file. Geometric checks that need the vehicle's size (a start inside an obstacle, two vehicles
closer than their size, formation slots closer than two hull radii plus a margin) are in
:func:`check_geometry`, called once the model is compiled and the vehicle radius has been read
back from the MJCF.

Limits (argued where they are defined, below): the physics step from
:data:`MIN_PHYSICS_DT_S` to :data:`MAX_PHYSICS_DT_S`, the control period at most
:data:`MAX_CONTROL_DT_S`; the log a flight keeps in memory at most :data:`MAX_LOG_BYTES`
(estimated by :func:`log_size_bytes`); formation targets without cycles, spacing from
:func:`min_formation_spacing_m` to :func:`max_formation_spacing_m`; scenario and vehicle names
plain file-name components of at most :data:`MAX_NAME_LENGTH` characters.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

from mjquad.errors import ConfigError
from mjquad.scenario.disturbances import Disturbances, disturbances_from_dict

#: Default physics step [s] (500 Hz).
DEFAULT_PHYSICS_DT_S = 0.002
#: Default control period [s] (50 Hz).
DEFAULT_CONTROL_DT_S = 0.02
#: The key of ``seed_figures`` that stands for any controller not named there.
ANY_CONTROLLER = "*"
#: The numbers N of the thesis' chapter-8 figures (Fig. 8.N) that flights can reproduce.
SEED_FIGURE_NUMBERS = range(1, 24)
#: Default distance [m] within which a waypoint counts as reached while it is active.
DEFAULT_REACH_TOLERANCE_M = 0.15
#: Relative tolerance on control_dt / physics_dt being a whole number (dm_control uses 1e-8).
RATE_RATIO_TOLERANCE = 1e-8
#: Horizontal half-extent of the arena [m]: the floor in assets/arena.xml is 10 m x 10 m half-size.
ARENA_HALF_EXTENT_M = 10.0
#: Highest altitude [m] a start or waypoint may have (the arena's limit is above it, see sim.py).
MAX_ALTITUDE_M = 6.0
#: Largest |x|, |y| [m] of a start, a waypoint or a formation follower's virtual point: one metre
#: inside the arena's edge, where leaving it counts as divergence (sim.ArenaLimits).
ARENA_LIMIT_M = ARENA_HALF_EXTENT_M - 1.0

# ----------------------------------------------------------------------------- limits
#
# Rates. The physics step must resolve the fastest dynamics of the vehicle and of MuJoCo's
# contacts, and not be so small that a flight takes absurdly long:
#
# - largest, 10 ms: MuJoCo's contacts are soft constraints whose reference response has the
#   default time constant solref[0] = 0.02 s (assets/ sets none), and MuJoCo requires that time
#   constant to be at least twice the timestep for stable contacts; 10 ms also leaves 3 explicit
#   Euler steps per time constant of the 0.03 s rotor lag of [disturbances] and ~80 per period of
#   the PD attitude loop (k_p = 64 1/s^2, omega_n = 8 rad/s);
# - smallest, 0.1 ms: already 300 steps per rotor-lag time constant, nothing faster is modelled;
#   one vehicle with the PD then simulates at ~30x real time (measured: ~370x at the default
#   2 ms), and every step costs 97 bytes of log for one vehicle (1 GiB per ~18 min of flight). A
#   smaller step only makes the run slower (1e-7 s: 20 000 times the default's steps).
#
# The control period is at least one physics step (a whole multiple of it) and at most 0.1 s
# (10 Hz, the low end of real quadrotor position loops): a command is held for a whole period,
# and an attitude loop closed at the control rate with the PD's omega_n = 8 rad/s has
# omega_n * T = 0.8 rad there, ~8 samples per natural period; measured on `square`, the MPC
# controllers reach 4 of 5 waypoints at 0.1 s and 1 of 5 at 0.2 s (the flight then tests the
# sample-and-hold, not the controller).

#: Smallest physics step [s] (10 kHz).
MIN_PHYSICS_DT_S = 1e-4
#: Largest physics step [s] (100 Hz): half MuJoCo's default contact time constant (0.02 s).
MAX_PHYSICS_DT_S = 1e-2
#: Largest control period [s] (10 Hz).
MAX_CONTROL_DT_S = 0.1

# Log memory. The whole Log (mjquad.simulation.log.Log) is held in memory during the flight, written
# uncompressed to log.npz (the same size) and replayed whole for the video. While the loop runs,
# working arrays at the control rate come on top (the 19-column state buffer, per-tick compute
# times, the disturbance realisation), and the metrics make temporaries at the physics rate:
# measured on a one-vehicle `square` of 4000 s (222 MiB of log), the run's memory grew by 1.2
# times the log while flying and 1.8 times it at its peak (metrics). 1 GiB of log is therefore
# about 2 GiB of memory for one run, safe on an ordinary 8 GiB machine, while allowing ~5.1 h
# of one vehicle at 500 Hz physics / 50 Hz control (1.8 h for three vehicles), 370 times the
# seed's longest flight (50 s). `mjquad compare` flies one run per worker at once: its peak is up to
# workers times that. duration_s needs no bound of its own: through this one it is at most
# ~26 h (one vehicle at the widest rates, 100 Hz physics and 10 Hz control).

#: Largest log a scenario may produce [bytes] (1 GiB), estimated by :func:`log_size_bytes`.
MAX_LOG_BYTES = 1 << 30

# Formation. Two vehicles' formation slots must be at least two hull radii apart plus a margin
# for tracking error. In the seed's formation flight the MPC controllers' followers stay within
# 0.15 m of their virtual points, the PD's within 0.35 m; measured, with the followers starting on
# their slots, the MPCs are collision-free from l_d = 0.60 m and the PD from l_d = 0.80 m (8
# collisions at 0.72 m). A 0.3 m margin (l_d >= 2 * 0.26 + 0.3 = 0.82 m for the seed's hull) is
# twice the MPCs' largest error and clears the PD's measured collisions.

#: Free space [m] required between two vehicles' hulls when both sit on their formation slots.
FORMATION_MARGIN_M = 0.3

# Names. The scenario name becomes part of a run directory's name (runs/<name>-<controller>-<time>,
# campaigns/<campaign>/<name>/...), a vehicle's name the prefix of its MJCF elements and a key of
# metrics.json: both must be plain, portable file-name components.

#: Longest scenario or vehicle name [characters].
MAX_NAME_LENGTH = 64
#: A scenario name: letters, digits, '_', '-', '.'; first a letter or digit (so never '.', '..' or
#: a hidden file), never last a '.' (Windows drops it).
SCENARIO_NAME_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9_.-]*[A-Za-z0-9_-])?$")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
#: Device names Windows reserves whatever the extension (CON, nul.txt...): not portable.
_RESERVED_NAMES = frozenset({"CON", "PRN", "AUX", "NUL"} | {f"{p}{i}" for p in ("COM", "LPT") for i in range(1, 10)})


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A vertical cylinder standing on the floor.

    Attributes:
        center: (x, y) of its axis [m], world frame.
        radius: radius R0 [m], > 0.
        height: height [m], > 0; it stands from z = 0 to z = height.
    """

    center: tuple[float, float]
    radius: float
    height: float = 2.0


#: Trajectory kinds of a ``[[vehicles]]`` entry's ``trajectory`` table → (required keys, optional keys).
TRAJECTORY_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "min-snap": (frozenset(), frozenset({"speed_mps", "segment_times_s"})),
    "circle": (frozenset({"center_m", "radius_m", "speed_mps", "altitude_m"}),
               frozenset({"direction", "phase_deg", "ramp_s"})),
    "lemniscate": (frozenset({"center_m", "size_m", "period_s", "altitude_m"}), frozenset({"ramp_s"})),
    "csv": (frozenset({"file"}), frozenset()),
}


@dataclasses.dataclass(frozen=True)
class TrajectorySpec:
    """A smooth reference of one vehicle, instead of its waypoint steps (see
    :mod:`mjquad.reference.trajectories` for the curves and docs/trajectories.md for the format).

    Attributes:
        kind: ``"min-snap"`` (through the start and the vehicle's ``waypoints``), ``"circle"``,
            ``"lemniscate"`` or ``"csv"``; each uses only its own keys (:data:`TRAJECTORY_KEYS`).
        speed_mps: circle: its speed [m/s]; min-snap: the mean speed [m/s] that sets each
            segment's time (its length over this speed); give it or ``segment_times_s``.
        segment_times_s: min-snap: the duration of each segment [s], one per waypoint.
        center_m: circle, lemniscate: (x, y) of the centre [m].
        radius_m: circle: radius [m].
        altitude_m: circle, lemniscate: z [m].
        direction: circle: ``"ccw"`` (default) or ``"cw"``, seen from above.
        phase_deg: circle: where it starts, the angle from +x about the centre [deg].
        size_m: lemniscate: the half-length along x [m] (it is half as wide along y).
        period_s: lemniscate: the time of one figure-eight [s].
        ramp_s: circle, lemniscate: start-up time [s] over which the speed rises from rest (0: none).
        file: csv: path of the file (relative to the scenario file; absolute once loaded).
    """

    kind: str
    speed_mps: float | None = None
    segment_times_s: tuple[float, ...] | None = None
    center_m: tuple[float, float] | None = None
    radius_m: float | None = None
    altitude_m: float | None = None
    direction: str = "ccw"
    phase_deg: float = 0.0
    size_m: float | None = None
    period_s: float | None = None
    ramp_s: float = 0.0
    file: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The TOML inline table: ``kind`` and the keys this kind uses that are set."""
        req, opt = TRAJECTORY_KEYS.get(self.kind, (frozenset(), frozenset()))
        out: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):
            if f.name in req | opt:
                v = getattr(self, f.name)
                if v is None or (f.name in opt and v == f.default):
                    continue
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


@dataclasses.dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of a scenario.

    Attributes:
        name: identifier, also the MJCF prefix of all its elements (``name/thrust1``...).
        start: (x, y, z) [m]; the vehicle hovers there at t = 0.
        waypoints: each (x, y, z) [m]; each is the reference for ``dwell_s`` seconds, in order,
            then the last one stays. Empty for formation followers.
        dwell_s: how long each waypoint is the reference [s].
        controller: registered controller name, or None to use the run's default.
        controller_params: parameter overrides of that controller, (key, value) pairs
            (see :mod:`mjquad.control.params`); validated when the run is prepared.
        vehicle: a built-in vehicle's name or the path of an MJCF file (see :mod:`mjquad.model.catalog`);
            a relative path is relative to the scenario file.
        trajectory: a smooth reference instead of the waypoint steps (:class:`TrajectorySpec`),
            or None for the steps. A ``min-snap`` trajectory passes through the waypoints
            (``dwell_s`` is then unused); the other kinds take no waypoints.
    """

    name: str
    start: tuple[float, float, float]
    waypoints: tuple[tuple[float, float, float], ...] = ()
    dwell_s: float = 10.0
    controller: str | None = None
    vehicle: str = "ardrone"
    controller_params: tuple[tuple[str, Any], ...] = ()
    trajectory: TrajectorySpec | None = None

    @property
    def reference_kind(self) -> str:
        """``"waypoints"`` (the steps) or the trajectory's kind."""
        return "waypoints" if self.trajectory is None else self.trajectory.kind

    @property
    def has_reference(self) -> bool:
        """True when the vehicle has its own reference (waypoints or a trajectory), i.e. it is
        not a formation follower.
        """
        return bool(self.waypoints) or self.trajectory is not None


@dataclasses.dataclass(frozen=True)
class Formation:
    """Leader–follower formation (docs/controllers.md#leader-follower-formation).

    Attributes:
        leader: name of the vehicle that flies the waypoints.
        followers: names of the followers; the first takes the left slot of the triangle
            (the thesis' follower 2), the second the right slot (follower 3).
        spacing_m: l_d, side of the equilateral triangle [m].
        targets: follower name → name of the vehicle whose measured state places its
            virtual point (the seed: the nearest one; in the triangle, the leader).
    """

    leader: str
    followers: tuple[str, ...]
    spacing_m: float = 1.3
    targets: tuple[tuple[str, str], ...] = ()

    def target_of(self, follower: str) -> str:
        return dict(self.targets).get(follower, self.leader)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything that defines a flight (see the module docstring for the TOML format)."""

    name: str
    duration_s: float
    vehicles: tuple[VehicleSpec, ...]
    obstacles: tuple[Obstacle, ...] = ()
    formation: Formation | None = None
    physics_dt_s: float = DEFAULT_PHYSICS_DT_S
    control_dt_s: float = DEFAULT_CONTROL_DT_S
    reach_tolerance_m: float = DEFAULT_REACH_TOLERANCE_M
    disturbances: Disturbances = Disturbances()
    #: The thesis' figure number (8.N: N) of this flight's first figure, per controller name
    #: (``"*"``: any other controller); empty for a flight that is not one of the thesis'.
    seed_figures: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        validate(self)

    def first_seed_figure(self, controller: str) -> int | None:
        """N of the thesis' Fig. 8.N that this flight's first figure reproduces when ``controller``
        flies it, or None: its figures are not the thesis'.
        """
        table = dict(self.seed_figures)
        return table.get(controller, table.get(ANY_CONTROLLER))

    @property
    def substeps(self) -> int:
        """Physics steps per control period (validated to be a whole number)."""
        return control_substeps(self.control_dt_s, self.physics_dt_s)

    def vehicle(self, name: str) -> VehicleSpec:
        for v in self.vehicles:
            if v.name == name:
                return v
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict in the TOML layout (used to write ``scenario.toml`` of a run)."""
        out: dict[str, Any] = {
            "name": self.name,
            "duration_s": self.duration_s,
            "physics_dt_s": self.physics_dt_s,
            "control_dt_s": self.control_dt_s,
            "reach_tolerance_m": self.reach_tolerance_m,
            "vehicles": [],
        }
        for v in self.vehicles:
            d: dict[str, Any] = {
                "name": v.name,
                "start": list(v.start),
                "waypoints": [list(w) for w in v.waypoints],
                "dwell_s": v.dwell_s,
            }
            if v.trajectory is not None:  # the steps' keys mean nothing to a trajectory
                del d["dwell_s"]
                if not v.waypoints:
                    del d["waypoints"]
            if v.controller is not None:
                d["controller"] = controller_entry(v.controller, v.controller_params)
            if v.vehicle != "ardrone":
                d["vehicle"] = v.vehicle
            if v.trajectory is not None:
                d["trajectory"] = v.trajectory.to_dict()
            out["vehicles"].append(d)
        if self.obstacles:
            out["obstacles"] = [
                {"center": list(o.center), "radius": o.radius, "height": o.height}
                for o in self.obstacles
            ]
        if self.formation is not None:
            f = self.formation
            out["formation"] = {
                "leader": f.leader,
                "followers": list(f.followers),
                "spacing_m": f.spacing_m,
            }
            if f.targets:
                out["formation"]["targets"] = dict(f.targets)
        if self.disturbances.any_on:
            out["disturbances"] = self.disturbances.to_dict()
        if self.seed_figures:
            out["seed_figures"] = dict(self.seed_figures)
        return out


def control_substeps(control_dt_s: float, physics_dt_s: float) -> int:
    """Number of physics steps per control period; ConfigError unless it is a whole number."""
    if not (physics_dt_s > 0 and math.isfinite(physics_dt_s)):
        raise ConfigError("physics_dt_s", f"expected a positive number of seconds, got {physics_dt_s!r}")
    if not (control_dt_s > 0 and math.isfinite(control_dt_s)):
        raise ConfigError("control_dt_s", f"expected a positive number of seconds, got {control_dt_s!r}")
    ratio = control_dt_s / physics_dt_s
    n = round(ratio)
    if n < 1 or abs(ratio - n) > RATE_RATIO_TOLERANCE * max(1.0, ratio):
        raise ConfigError(
            "control_dt_s",
            f"expected a whole multiple of physics_dt_s = {physics_dt_s} s, got {control_dt_s} s "
            f"(ratio {ratio:.6g})",
        )
    return n


def _positive(field: str, x: float, unit: str) -> None:
    if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
        raise ConfigError(field, f"expected a positive number [{unit}], got {x!r}")


def _point(field: str, p: Any, n: int) -> tuple[float, ...]:
    if (
        not isinstance(p, (list, tuple))
        or len(p) != n
        or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)
    ):
        raise ConfigError(field, f"expected a list of {n} numbers [m], got {p!r}")
    if not all(math.isfinite(c) for c in p):
        raise ConfigError(field, f"expected finite numbers [m], got {p!r}")
    return tuple(float(c) for c in p)


def _reserved(name: str) -> bool:
    return name.split(".", 1)[0].upper() in _RESERVED_NAMES


def check_scenario_name(name: Any, hint: str = "") -> None:
    """ConfigError unless ``name`` is a plain, portable file-name component (:data:`SCENARIO_NAME_RE`)."""
    if not isinstance(name, str) or len(name) > MAX_NAME_LENGTH or not SCENARIO_NAME_RE.match(name) or _reserved(name):
        raise ConfigError(
            "name",
            f"expected a plain file name of 1 to {MAX_NAME_LENGTH} characters (letters, digits, '_', '-', '.'; "
            f"starting with a letter or digit, not ending with '.'; not a reserved device name such as CON), "
            f"got {name!r}{hint}",
        )


def log_size_bytes(duration_s: float, physics_dt_s: float, control_dt_s: float, n_vehicles: int,
                   wind: bool = False, noise: bool = False) -> int:
    """Bytes of the arrays of the :class:`mjquad.simulation.log.Log` a completed flight produces.

    The loop runs K = round(duration_s / control_dt_s) control ticks of S = control_dt_s /
    physics_dt_s physics steps (N = K S), as :class:`mjquad.simulation.simulation.Simulator` does. With V vehicles
    (each a free body, nq = 7 V, and 4 rotors, nu = 4 V) and 8-byte floats:

    - per tick: ``t`` 1 + ``pos``, ``vel``, ``euler``, ``euler_rates``, ``ref`` 3 V each +
      ``command``, ``thrust`` 4 V each = 8 (1 + 23 V) bytes; with wind on, ``wind_mps`` 3 floats
      more; with sensor noise on, ``sensor_noise`` 12 V floats more;
    - per physics step: ``t_phys`` 1 + ``qpos`` 7 V + ``ctrl`` 4 V floats and ``saturated`` V
      booleans = 8 (1 + 11 V) + V bytes;
    - once: ``qpos_initial``, 7 V floats.

    Events (the contacts list) and scalars are not counted. A flight that stops early has less.
    """
    V = int(n_vehicles)
    K = round(duration_s / control_dt_s)
    S = control_substeps(control_dt_s, physics_dt_s)
    per_tick = 8 * (1 + 23 * V) + (8 * 3 if wind else 0) + (8 * 12 * V if noise else 0)
    per_step = 8 * (1 + 11 * V) + V
    return 8 * 7 * V + K * (per_tick + S * per_step)


def _bytes_text(n: float) -> str:
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _check_log_size(s: Scenario) -> None:
    V = len(s.vehicles)
    wind, noise = s.disturbances.wind_on, s.disturbances.noise_on
    est = log_size_bytes(s.duration_s, s.physics_dt_s, s.control_dt_s, V, wind, noise)
    if est <= MAX_LOG_BYTES:
        return
    one_tick = log_size_bytes(s.control_dt_s, s.physics_dt_s, s.control_dt_s, V, wind, noise) - 8 * 7 * V
    k_max = max(0, (MAX_LOG_BYTES - 8 * 7 * V) // one_tick)
    d_max = math.floor(k_max * s.control_dt_s * 1e3) / 1e3  # rounded down: this duration fits
    raise ConfigError(
        "duration_s",
        f"the flight's log would take {_bytes_text(est)} of memory ({V} vehicle{'s' if V != 1 else ''}, "
        f"{s.physics_dt_s:g} s physics step, {s.control_dt_s:g} s control period), more than the bound "
        f"MAX_LOG_BYTES = {_bytes_text(MAX_LOG_BYTES)}; expected duration_s <= {d_max} s "
        f"for these rates and vehicles, got {s.duration_s:g}",
    )


def _check_rates(s: Scenario) -> None:
    dt = s.physics_dt_s
    if isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0 and not (MIN_PHYSICS_DT_S <= dt <= MAX_PHYSICS_DT_S):
        raise ConfigError(
            "physics_dt_s",
            f"expected a physics step from {MIN_PHYSICS_DT_S:g} s to {MAX_PHYSICS_DT_S:g} s "
            f"({1 / MAX_PHYSICS_DT_S:g} Hz to {1 / MIN_PHYSICS_DT_S:g} Hz), got {dt:g} s",
        )
    control_substeps(s.control_dt_s, s.physics_dt_s)
    if s.control_dt_s > MAX_CONTROL_DT_S:
        raise ConfigError(
            "control_dt_s",
            f"expected a control period of at most {MAX_CONTROL_DT_S:g} s ({1 / MAX_CONTROL_DT_S:g} Hz), got {s.control_dt_s:g} s",
        )


def slot_offsets(fm: Formation) -> dict[str, tuple[str, tuple[float, float]]]:
    """follower → (root, offset) at unit spacing and yaw 0 [m per m of spacing_m].

    The root is the vehicle with waypoints at the end of the follower's chain of targets (the
    leader in the triangle); the offset is where the follower's virtual point sits from the
    root's position when every vehicle of the chain has yaw 0, the yaw every reference holds
    (:meth:`mjquad.reference.trajectories.Reference.yaw`). Slot +1 (the first follower) is (−√3/2, +½), slot
    −1 (−√3/2, −½) from its target (:func:`mjquad.reference.formation.virtual_point`). The targets must
    form no cycle (:func:`validate` checks that first).
    """
    from mjquad.reference.formation import virtual_point

    targets = {f: fm.target_of(f) for f in fm.followers}
    out: dict[str, tuple[str, tuple[float, float]]] = {}
    for f in fm.followers:
        x = y = 0.0
        cur = f
        while cur in targets:
            dx, dy = virtual_point(0.0, 0.0, 0.0, 1.0, 1 if fm.followers.index(cur) == 0 else -1)
            x, y = x + dx, y + dy
            cur = targets[cur]
        out[f] = (cur, (x, y))
    return out


def max_formation_spacing_m(s: Scenario, paths: Mapping[str, Any] | None = None) -> float:
    """Largest spacing_m [m] for which every follower's virtual point, for its root vehicle at
    its start and at each of its waypoints (yaw 0), lies within ``|x|, |y| <= ARENA_LIMIT_M``.

    Between two waypoints the root flies (about) the straight segment, so the virtual point
    flies the same segment shifted by a fixed offset; the box being convex, its ends inside
    mean all of it is. A root with a trajectory counts the points of ``paths[root]`` (its
    reference at every control tick, (N, 3) [m]) instead, when given. Infinite without a formation.
    """
    fm = s.formation
    best = math.inf
    if fm is None:
        return best
    for root, (ox, oy) in slot_offsets(fm).values():
        v = s.vehicle(root)
        pts = [v.start, *v.waypoints]
        if paths is not None and root in paths:
            P = paths[root]
            pts += [(float(P[:, 0].min()), float(P[:, 1].min())), (float(P[:, 0].max()), float(P[:, 1].max()))]
        for p in pts:
            for c, o in ((p[0], ox), (p[1], oy)):
                if abs(o) > 1e-12:
                    best = min(best, (ARENA_LIMIT_M - math.copysign(1.0, o) * c) / abs(o))
    return best


def _check_formation_targets(s: Scenario, paths: Mapping[str, Any] | None = None) -> None:
    fm = s.formation
    assert fm is not None
    targets = {f: fm.target_of(f) for f in fm.followers}
    for f in fm.followers:
        chain = [f]
        while targets.get(chain[-1]) in targets:
            nxt = targets[chain[-1]]
            if nxt in chain:
                cyc = chain[chain.index(nxt):] + [nxt]
                raise ConfigError(
                    "formation.targets",
                    f"the followers' targets form a cycle {' -> '.join(cyc)}; expected every chain of targets "
                    f"to end at the leader or another vehicle with waypoints or a trajectory",
                )
            chain.append(nxt)
    lmax = max_formation_spacing_m(s, paths)
    if fm.spacing_m > lmax:
        raise ConfigError(
            "formation.spacing_m",
            f"a follower's virtual point would leave the arena (|x|, |y| <= {ARENA_LIMIT_M:g} m) for the waypoints "
            f"of its target at yaw 0; expected spacing_m <= {lmax:.4g} m for these waypoints, got {fm.spacing_m:g}",
        )


#: Largest tilt [rad] a circle or lemniscate may ask for, θ ≈ atan(a/g) at its largest
#: acceleration a: 30°. Beyond it the hover linearisation that both controllers' feed-forward
#: uses (θ ≈ a/g) is off by more than 10% and the seed's vehicles have little thrust left for
#: altitude (cos 30° = 0.87 of the thrust is vertical).
MAX_TRAJECTORY_TILT_RAD = math.radians(30.0)
#: Gravity [m/s²] for the tilt check above (the vehicles' own g is read from the MJCF later;
#: MuJoCo's default, which the arena keeps).
STANDARD_GRAVITY_MPS2 = 9.81


def _float_field(field: str, x: Any, unit: str, strict: bool = True) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or (x <= 0 if strict else x < 0):
        kind = "positive" if strict else "non-negative"
        raise ConfigError(field, f"expected a {kind} number of {unit}, got {x!r}")
    return float(x)


def check_trajectory(f: str, v: VehicleSpec) -> None:
    """Structural checks of ``v.trajectory`` (``f``: the vehicle's field, ``vehicles[i]``): its
    kind and keys, every value's type, sign and unit, the curve inside the arena and below
    :data:`MAX_ALTITUDE_M` (circle and lemniscate: their extent; min-snap: its polynomial, sampled
    by :func:`check_trajectory_path` once the vehicle is known), and how much tilt it asks for.
    A CSV file is read when the references are made (its path may still be relative here).
    """
    tr = v.trajectory
    ft = f"{f}.trajectory"
    if not isinstance(tr, TrajectorySpec):
        raise ConfigError(ft, f"expected a TrajectorySpec, got {type(tr).__name__}")
    if tr.kind not in TRAJECTORY_KEYS:
        raise ConfigError(f"{ft}.kind", f"expected one of {sorted(TRAJECTORY_KEYS)}, got {tr.kind!r}")
    req, opt = TRAJECTORY_KEYS[tr.kind]
    for fld in dataclasses.fields(TrajectorySpec):
        val = getattr(tr, fld.name)
        if fld.name == "kind":
            continue
        if fld.name not in req | opt and val != fld.default:
            raise ConfigError(f"{ft}.{fld.name}",
                              f"not used by a {tr.kind!r} trajectory (its keys: {sorted(req | opt)})")
        if fld.name in req and val is None:
            raise ConfigError(f"{ft}.{fld.name}", f"missing required key of a {tr.kind!r} trajectory")
    if tr.kind == "min-snap":
        if not v.waypoints:
            raise ConfigError(f"{f}.waypoints", "a min-snap trajectory passes through waypoints: expected at least one")
        if (tr.speed_mps is None) == (tr.segment_times_s is None):
            raise ConfigError(ft, "expected either speed_mps (a mean speed) or segment_times_s (one per waypoint), "
                                  "not both or neither")
        knots = [v.start, *v.waypoints]
        if tr.speed_mps is not None:
            _float_field(f"{ft}.speed_mps", tr.speed_mps, "m/s")
            for j in range(len(v.waypoints)):
                if math.dist(knots[j], knots[j + 1]) == 0.0:
                    raise ConfigError(f"{f}.waypoints[{j}]",
                                      "a segment of length 0 has no time at a mean speed: give segment_times_s")
        else:
            ts = tr.segment_times_s
            if not isinstance(ts, (list, tuple)) or len(ts) != len(v.waypoints):
                raise ConfigError(f"{ft}.segment_times_s",
                                  f"expected {len(v.waypoints)} durations [s] (one per waypoint), got {ts!r}")
            for j, x in enumerate(ts):
                _float_field(f"{ft}.segment_times_s[{j}]", x, "seconds")
        return
    if v.waypoints:
        raise ConfigError(f"{f}.waypoints", f"a {tr.kind!r} trajectory takes no waypoints")
    if tr.kind == "csv":
        if not isinstance(tr.file, str) or not tr.file:
            raise ConfigError(f"{ft}.file", f"expected the path of a CSV file, got {tr.file!r}")
        return
    _point(f"{ft}.center_m", tr.center_m, 2)
    z = tr.altitude_m
    if isinstance(z, bool) or not isinstance(z, (int, float)) or not math.isfinite(z):
        raise ConfigError(f"{ft}.altitude_m", f"expected a number of metres, got {z!r}")
    if z > MAX_ALTITUDE_M:
        raise ConfigError(f"{ft}.altitude_m", f"expected at most {MAX_ALTITUDE_M} m, got {z}")
    _float_field(f"{ft}.ramp_s", tr.ramp_s, "seconds", strict=False)
    if tr.kind == "circle":
        r = _float_field(f"{ft}.radius_m", tr.radius_m, "metres")
        speed = _float_field(f"{ft}.speed_mps", tr.speed_mps, "m/s")
        if tr.direction not in ("ccw", "cw"):
            raise ConfigError(f"{ft}.direction", f"expected \"ccw\" or \"cw\", got {tr.direction!r}")
        ph = tr.phase_deg
        if isinstance(ph, bool) or not isinstance(ph, (int, float)) or not math.isfinite(ph):
            raise ConfigError(f"{ft}.phase_deg", f"expected a number of degrees, got {ph!r}")
        half = (r, r)
        acc, what = speed**2 / r, "speed_mps"
    else:
        a = _float_field(f"{ft}.size_m", tr.size_m, "metres")
        period = _float_field(f"{ft}.period_s", tr.period_s, "seconds")
        half = (a, a / 2)
        # once at speed: |r̈| = ω² a |(sin φ, 2 sin 2φ)| with ω = 2π/T, at most about 2.03 ω² a
        w = 2.0 * math.pi / period
        phi = [k * math.pi / 1800.0 for k in range(3600)]
        acc, what = w * w * a * max(math.hypot(math.sin(p), 2.0 * math.sin(2.0 * p)) for p in phi), "period_s"
    for axis, (c, h) in enumerate(zip(tr.center_m, half)):
        if abs(c) + h > ARENA_LIMIT_M:
            raise ConfigError(ft, f"the {tr.kind} reaches |{'xy'[axis]}| = {abs(c) + h:g} m; "
                                  f"expected within {ARENA_LIMIT_M} m (inside the arena)")
    tilt = math.atan(acc / STANDARD_GRAVITY_MPS2)
    if tilt > MAX_TRAJECTORY_TILT_RAD:
        raise ConfigError(
            f"{ft}.{what}",
            f"the {tr.kind} needs an acceleration of {acc:.3g} m/s² (a tilt of {math.degrees(tilt):.1f} deg); "
            f"expected at most {math.degrees(MAX_TRAJECTORY_TILT_RAD):g} deg",
        )


def validate(s: Scenario) -> None:
    """Structural validation of a scenario (everything that needs no vehicle model)."""
    check_scenario_name(s.name)
    _positive("duration_s", s.duration_s, "s")
    _check_rates(s)
    if s.duration_s < s.control_dt_s:
        raise ConfigError("duration_s", f"expected at least one control period ({s.control_dt_s} s), got {s.duration_s}")
    _positive("reach_tolerance_m", s.reach_tolerance_m, "m")
    for k, n in s.seed_figures:
        if isinstance(n, bool) or not isinstance(n, int) or n not in SEED_FIGURE_NUMBERS:
            raise ConfigError(f"seed_figures.{k}", f"expected the number N of a thesis figure 8.N, "
                                                   f"{SEED_FIGURE_NUMBERS[0]} to {SEED_FIGURE_NUMBERS[-1]}, got {n!r}")
    if not s.vehicles:
        raise ConfigError("vehicles", "expected at least one [[vehicles]] entry")
    names = set()
    for i, v in enumerate(s.vehicles):
        f = f"vehicles[{i}]"
        if not isinstance(v.name, str) or len(v.name) > MAX_NAME_LENGTH or not _NAME_RE.match(v.name) or _reserved(v.name):
            raise ConfigError(
                f"{f}.name",
                f"expected an identifier of 1 to {MAX_NAME_LENGTH} characters (a letter, then letters, digits, _ or -; "
                f"not a reserved device name such as CON), got {v.name!r}",
            )
        if v.name in names:
            raise ConfigError(f"{f}.name", f"duplicate vehicle name {v.name!r}")
        names.add(v.name)
        _point(f"{f}.start", v.start, 3)
        for j, w in enumerate(v.waypoints):
            _point(f"{f}.waypoints[{j}]", w, 3)
        _positive(f"{f}.dwell_s", v.dwell_s, "s")
        for j, p in [(-1, v.start)] + list(enumerate(v.waypoints)):
            fld = f"{f}.start" if j < 0 else f"{f}.waypoints[{j}]"
            if max(abs(p[0]), abs(p[1])) > ARENA_LIMIT_M:
                raise ConfigError(fld, f"expected |x|, |y| <= {ARENA_LIMIT_M} m (inside the arena), got {list(p)}")
            if p[2] > MAX_ALTITUDE_M:
                raise ConfigError(fld, f"expected z <= {MAX_ALTITUDE_M} m, got {p[2]}")
        if v.controller is not None and not isinstance(v.controller, str):
            raise ConfigError(f"{f}.controller", f"expected a controller name, got {v.controller!r}")
        if v.controller_params and (v.controller is None or not isinstance(v.controller_params, tuple)
                                    or not all(isinstance(kv, tuple) and len(kv) == 2 and isinstance(kv[0], str)
                                               for kv in v.controller_params)):
            raise ConfigError(f"{f}.controller",
                              f"expected (key, value) pairs of a named controller, got {v.controller_params!r}")
        if v.trajectory is not None:
            check_trajectory(f, v)
    for i, o in enumerate(s.obstacles):
        f = f"obstacles[{i}]"
        _point(f"{f}.center", o.center, 2)
        _positive(f"{f}.radius", o.radius, "m")
        _positive(f"{f}.height", o.height, "m")
    fm = s.formation
    if fm is not None:
        if fm.leader not in names:
            raise ConfigError("formation.leader", f"expected one of the vehicle names {sorted(names)}, got {fm.leader!r}")
        if not s.vehicle(fm.leader).has_reference:
            raise ConfigError("formation.leader", f"the leader {fm.leader!r} needs waypoints or a trajectory")
        if not fm.followers:
            raise ConfigError("formation.followers", "expected at least one follower")
        if len(fm.followers) > 2:
            raise ConfigError("formation.followers", f"expected at most 2 followers (the triangle of the thesis' §7), got {len(fm.followers)}")
        for j, fn in enumerate(fm.followers):
            if fn not in names or fn == fm.leader or list(fm.followers).count(fn) > 1:
                raise ConfigError(f"formation.followers[{j}]", f"expected a distinct vehicle other than the leader, got {fn!r}")
            if s.vehicle(fn).waypoints:
                raise ConfigError(f"vehicles.{fn}.waypoints", "a formation follower gets no waypoints (it tracks its virtual point)")
            if s.vehicle(fn).trajectory is not None:
                raise ConfigError(f"vehicles.{fn}.trajectory",
                                  "a formation follower gets no trajectory (it tracks its virtual point)")
        _positive("formation.spacing_m", fm.spacing_m, "m")
        for fn, tn in fm.targets:
            if fn not in fm.followers:
                raise ConfigError(f"formation.targets.{fn}", f"expected a follower name {list(fm.followers)}")
            if tn not in names or tn == fn:
                raise ConfigError(f"formation.targets.{fn}", f"expected another vehicle's name, got {tn!r}")
    followers = set(fm.followers) if fm else set()
    for i, v in enumerate(s.vehicles):
        if v.name not in followers and not v.has_reference:
            raise ConfigError(f"vehicles[{i}].waypoints",
                              "expected at least one waypoint [[x, y, z], ...] (or a trajectory)")
    if fm is not None:
        _check_formation_targets(s)
    _check_log_size(s)


def check_geometry(s: Scenario, vehicle_radius_m: float, vehicle_half_height_m: float,
                   paths: Mapping[str, tuple[Any, Any]] | None = None) -> None:
    """Geometric validation that needs the vehicle's size (read back from the MJCF).

    Rejects a start or waypoint whose vehicle hull would overlap an obstacle or the floor, and
    two vehicles whose hulls would overlap at the start. ``paths`` (vehicle name → (times [s],
    (N, 3) reference positions [m]) at the control ticks, for the vehicles with a trajectory)
    are checked by :func:`check_trajectory_path`.
    """
    for i, v in enumerate(s.vehicles):
        if paths is not None and v.name in paths:
            check_trajectory_path(s, i, *paths[v.name], vehicle_radius_m, vehicle_half_height_m)
    for i, v in enumerate(s.vehicles):
        pts = [(f"vehicles[{i}].start", v.start)] + [
            (f"vehicles[{i}].waypoints[{j}]", w) for j, w in enumerate(v.waypoints)
        ]
        for fld, p in pts:
            if p[2] - vehicle_half_height_m <= 0.0:
                raise ConfigError(fld, f"expected z > {vehicle_half_height_m} m (the hull above the floor), got z = {p[2]} m")
            for k, o in enumerate(s.obstacles):
                d = math.hypot(p[0] - o.center[0], p[1] - o.center[1])
                if d < o.radius + vehicle_radius_m and p[2] - vehicle_half_height_m < o.height:
                    raise ConfigError(
                        fld,
                        f"the vehicle (radius {vehicle_radius_m} m) at {list(p)} would be inside obstacles[{k}] "
                        f"(centre {list(o.center)}, radius {o.radius} m): axis distance {d:.3f} m, "
                        f"expected at least {o.radius + vehicle_radius_m:.3f} m",
                    )
    for i, a in enumerate(s.vehicles):
        for j in range(i + 1, len(s.vehicles)):
            b = s.vehicles[j]
            d = math.dist(a.start, b.start)
            if d < 2.0 * vehicle_radius_m:
                raise ConfigError(
                    f"vehicles[{j}].start",
                    f"{b.name!r} starts {d:.3f} m from {a.name!r}; expected at least {2 * vehicle_radius_m:.3f} m (two hull radii)",
                )
    if s.formation is not None:
        check_formation_spacing(s.formation, vehicle_radius_m)
        if paths:
            _check_formation_targets(s, {k: p for k, (_, p) in paths.items()})


def check_trajectory_path(s: Scenario, i: int, times, pos, vehicle_radius_m: float,
                          vehicle_half_height_m: float) -> None:
    """The reference positions ``pos`` (N, 3) [m] of vehicle ``i``'s trajectory at ``times`` [s]
    (every control tick: what the controllers are asked to track) inside the arena, below
    :data:`MAX_ALTITUDE_M`, with the hull above the floor and outside every obstacle; the error
    names the first time that is not.
    """
    import numpy as np

    ft = f"vehicles[{i}].trajectory"
    P = np.asarray(pos, dtype=float).reshape(-1, 3)
    T = np.asarray(times, dtype=float).reshape(-1)
    if not np.isfinite(P).all():
        raise ConfigError(ft, "the trajectory has non-finite positions")

    def first(mask: np.ndarray) -> int | None:
        idx = np.flatnonzero(mask)
        return int(idx[0]) if len(idx) else None

    checks = [
        (np.maximum(np.abs(P[:, 0]), np.abs(P[:, 1])) > ARENA_LIMIT_M,
         f"expected |x|, |y| <= {ARENA_LIMIT_M} m (inside the arena)"),
        (P[:, 2] > MAX_ALTITUDE_M, f"expected z <= {MAX_ALTITUDE_M} m"),
        (P[:, 2] - vehicle_half_height_m <= 0.0, f"expected z > {vehicle_half_height_m} m (the hull above the floor)"),
    ]
    for k, o in enumerate(s.obstacles):
        d = np.hypot(P[:, 0] - o.center[0], P[:, 1] - o.center[1])
        checks.append(((d < o.radius + vehicle_radius_m) & (P[:, 2] - vehicle_half_height_m < o.height),
                       f"the vehicle (radius {vehicle_radius_m} m) would be inside obstacles[{k}] "
                       f"(centre {list(o.center)}, radius {o.radius} m)"))
    for mask, what in checks:
        j = first(mask)
        if j is not None:
            raise ConfigError(ft, f"{what}; the reference at t = {T[j]:.3f} s is at "
                                  f"({P[j, 0]:.3f}, {P[j, 1]:.3f}, {P[j, 2]:.3f}) m")


def min_formation_spacing_m(fm: Formation, vehicle_radius_m: float) -> float:
    """Smallest spacing_m [m] that keeps every two vehicles of a formation at least
    2 ``vehicle_radius_m`` + :data:`FORMATION_MARGIN_M` apart (centres) when all sit on their slots.

    Slots are compared within one chain of targets (same root vehicle), at yaw 0; the distances
    scale with spacing_m (in the triangle, and in a chain, the closest pair is l_d apart).
    """
    pts: dict[str, list[tuple[str, tuple[float, float]]]] = {}
    for f, (root, off) in slot_offsets(fm).items():
        pts.setdefault(root, [(root, (0.0, 0.0))]).append((f, off))
    closest = math.inf
    for members in pts.values():
        for i, (_, a) in enumerate(members):
            for _, b in members[i + 1:]:
                closest = min(closest, math.dist(a, b))
    return (2.0 * vehicle_radius_m + FORMATION_MARGIN_M) / closest


def check_formation_spacing(fm: Formation, vehicle_radius_m: float) -> None:
    """ConfigError when two formation slots are closer than two hull radii plus the margin."""
    need = 2.0 * vehicle_radius_m + FORMATION_MARGIN_M
    lmin = min_formation_spacing_m(fm, vehicle_radius_m)
    if fm.spacing_m < lmin:
        raise ConfigError(
            "formation.spacing_m",
            f"two vehicles on their formation slots would be {fm.spacing_m * need / lmin:.3f} m apart (centres); "
            f"expected at least 2 hull radii + {FORMATION_MARGIN_M:g} m margin = {need:.3f} m, i.e. spacing_m >= {lmin:.4g} m, "
            f"got {fm.spacing_m:g}",
        )


# ----------------------------------------------------------------------------- TOML loading

_TOP_KEYS = {"name", "duration_s", "physics_dt_s", "control_dt_s", "reach_tolerance_m", "vehicles", "obstacles", "formation", "disturbances",
             "seed_figures"}
_VEHICLE_KEYS = {"name", "start", "waypoints", "dwell_s", "controller", "vehicle", "trajectory"}
_OBSTACLE_KEYS = {"center", "radius", "height"}
_FORMATION_KEYS = {"leader", "followers", "spacing_m", "targets"}


def _check_keys(field: str, d: Any, allowed: set[str], required: set[str]) -> None:
    if not isinstance(d, Mapping):
        raise ConfigError(field or "scenario", f"expected a table, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            raise ConfigError(f"{field}.{k}" if field else k, f"unknown key (expected one of {sorted(allowed)})")
    for k in sorted(required):
        if k not in d:
            raise ConfigError(f"{field}.{k}" if field else k, "missing required key")


def _number(field: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ConfigError(field, f"expected a number, got {x!r}")
    return float(x)


def _string(field: str, x: Any) -> str:
    if not isinstance(x, str):
        raise ConfigError(field, f"expected a string, got {x!r}")
    return x


def _controller_fields(field: str, x: Any) -> dict[str, Any]:
    """``controller`` and ``controller_params`` of a [[vehicles]] entry's ``controller``: a name,
    a spec string ``"mpc[horizon_s=1.5]"`` or a table ``{ name = "mpc", horizon_s = 1.5 }``.
    """
    from mjquad.control.params import parse_spec

    if isinstance(x, Mapping):
        if "name" not in x:
            raise ConfigError(f"{field}.name", "missing required key (the controller's name)")
        name, over = parse_spec(_string(f"{field}.name", x["name"]), field)
        extra = {k: v for k, v in x.items() if k != "name"}
        for k in extra:
            if k in over:
                raise ConfigError(f"{field}.{k}", "given twice (in the name's spec and in the table)")
        over.update(extra)
    elif isinstance(x, str):
        name, over = parse_spec(x, field)
    else:
        raise ConfigError(field, f"expected a controller name, a spec such as \"mpc[horizon_s=1.5]\" or a table "
                                 f"{{ name = \"mpc\", horizon_s = 1.5 }}, got {x!r}")
    return {"controller": name, "controller_params": tuple((k, _frozen(v)) for k, v in over.items())}


def _frozen(v: Any) -> Any:
    return tuple(_frozen(x) for x in v) if isinstance(v, list) else v


def controller_entry(name: str, params: Any = ()) -> str | dict[str, Any]:
    """The TOML ``controller`` value of a vehicle: its name alone, or the table ``{ name = …, key
    = value, … }`` (a parameter set to None is left out: None is every optional one's default).
    """
    items = dict(params)
    if not items:
        return name
    return {"name": name, **{k: list(v) if isinstance(v, tuple) else v for k, v in items.items() if v is not None}}


def trajectory_from_dict(field: str, d: Any) -> TrajectorySpec:
    """A :class:`TrajectorySpec` from a ``trajectory`` inline table: ``kind`` first, then only
    that kind's keys (:data:`TRAJECTORY_KEYS`), each of the right type; the values' ranges
    are checked by :func:`check_trajectory` (through :func:`validate`).
    """
    if not isinstance(d, Mapping):
        raise ConfigError(field, f"expected an inline table {{ kind = \"circle\", ... }}, got {d!r}")
    if "kind" not in d:
        raise ConfigError(f"{field}.kind", f"missing required key (one of {sorted(TRAJECTORY_KEYS)})")
    kind = _string(f"{field}.kind", d["kind"])
    if kind not in TRAJECTORY_KEYS:
        raise ConfigError(f"{field}.kind", f"expected one of {sorted(TRAJECTORY_KEYS)}, got {kind!r}")
    req, opt = TRAJECTORY_KEYS[kind]
    _check_keys(field, d, set(req | opt | {"kind"}), set(req))
    kw: dict[str, Any] = {}
    for k, x in d.items():
        fk = f"{field}.{k}"
        if k == "kind":
            continue
        if k in ("direction", "file"):
            kw[k] = _string(fk, x)
        elif k == "center_m":
            kw[k] = _point(fk, x, 2)
        elif k == "segment_times_s":
            if not isinstance(x, list):
                raise ConfigError(fk, f"expected a list of durations [s], got {x!r}")
            kw[k] = tuple(_number(f"{fk}[{j}]", t) for j, t in enumerate(x))
        else:
            kw[k] = _number(fk, x)
    return TrajectorySpec(kind=kind, **kw)


def scenario_from_dict(d: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from the TOML layout, rejecting unknown keys and bad types."""
    _check_keys("", d, _TOP_KEYS, {"duration_s", "vehicles"})
    vehicles = []
    raw_v = d["vehicles"]
    if not isinstance(raw_v, list):
        raise ConfigError("vehicles", "expected an array of tables [[vehicles]]")
    for i, rv in enumerate(raw_v):
        f = f"vehicles[{i}]"
        _check_keys(f, rv, _VEHICLE_KEYS, {"name", "start"})
        wps = rv.get("waypoints", [])
        if not isinstance(wps, list):
            raise ConfigError(f"{f}.waypoints", f"expected a list of [x, y, z] points [m], got {wps!r}")
        traj = trajectory_from_dict(f"{f}.trajectory", rv["trajectory"]) if "trajectory" in rv else None
        if traj is not None and "dwell_s" in rv:
            raise ConfigError(f"{f}.dwell_s",
                              f"not used with a trajectory (kind {traj.kind!r}): each is timed by its own parameters")
        vehicles.append(
            VehicleSpec(
                trajectory=traj,
                name=_string(f"{f}.name", rv["name"]),
                start=_point(f"{f}.start", rv["start"], 3),  # type: ignore[arg-type]
                waypoints=tuple(_point(f"{f}.waypoints[{j}]", w, 3) for j, w in enumerate(wps)),  # type: ignore[misc]
                dwell_s=_number(f"{f}.dwell_s", rv.get("dwell_s", 10.0)),
                vehicle=_string(f"{f}.vehicle", rv["vehicle"]) if "vehicle" in rv else "ardrone",
                **_controller_fields(f"{f}.controller", rv["controller"]) if "controller" in rv else {},
            )
        )
    obstacles = []
    raw_o = d.get("obstacles", [])
    if not isinstance(raw_o, list):
        raise ConfigError("obstacles", "expected an array of tables [[obstacles]]")
    for i, ro in enumerate(raw_o):
        f = f"obstacles[{i}]"
        _check_keys(f, ro, _OBSTACLE_KEYS, {"center", "radius"})
        obstacles.append(
            Obstacle(
                center=_point(f"{f}.center", ro["center"], 2),  # type: ignore[arg-type]
                radius=_number(f"{f}.radius", ro["radius"]),
                height=_number(f"{f}.height", ro.get("height", 2.0)),
            )
        )
    formation = None
    if "formation" in d:
        rf = d["formation"]
        _check_keys("formation", rf, _FORMATION_KEYS, {"leader", "followers"})
        fol = rf["followers"]
        if not isinstance(fol, list):
            raise ConfigError("formation.followers", f"expected a list of vehicle names, got {fol!r}")
        targets = rf.get("targets", {})
        if not isinstance(targets, Mapping):
            raise ConfigError("formation.targets", f"expected a table follower = \"vehicle\", got {targets!r}")
        formation = Formation(
            leader=_string("formation.leader", rf["leader"]),
            followers=tuple(_string(f"formation.followers[{j}]", x) for j, x in enumerate(fol)),
            spacing_m=_number("formation.spacing_m", rf.get("spacing_m", 1.3)),
            targets=tuple((str(k), _string(f"formation.targets.{k}", t)) for k, t in targets.items()),
        )
    if "name" not in d:
        check_scenario_name(default_name, hint=" (taken from the scenario file's name; set name = \"...\" in the file)")
    return Scenario(
        name=_string("name", d.get("name", default_name)),
        duration_s=_number("duration_s", d["duration_s"]),
        vehicles=tuple(vehicles),
        obstacles=tuple(obstacles),
        formation=formation,
        physics_dt_s=_number("physics_dt_s", d.get("physics_dt_s", DEFAULT_PHYSICS_DT_S)),
        control_dt_s=_number("control_dt_s", d.get("control_dt_s", DEFAULT_CONTROL_DT_S)),
        reach_tolerance_m=_number("reach_tolerance_m", d.get("reach_tolerance_m", DEFAULT_REACH_TOLERANCE_M)),
        disturbances=disturbances_from_dict(d.get("disturbances", {})),
        seed_figures=_seed_figures(d.get("seed_figures", {})),
    )


def _seed_figures(d: Any) -> tuple[tuple[str, int], ...]:
    if not isinstance(d, Mapping):
        raise ConfigError("seed_figures", f"expected a table controller = number, e.g. {{ pd = 1, \"*\" = 5 }}, got {d!r}")
    return tuple((str(k), v) for k, v in d.items())


def load_scenario_file(path: str | Path) -> Scenario:
    """Read a TOML scenario file; every problem is a one-line :class:`ConfigError`."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as e:
        raise ConfigError(str(p), f"cannot read scenario file: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise ConfigError(str(p), "expected a UTF-8 TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(str(p), f"malformed TOML: {e}") from None
    return with_vehicle_paths(scenario_from_dict(data, default_name=p.stem), p.parent)


def with_vehicle_paths(s: Scenario, base_dir: Path) -> Scenario:
    """``s`` with each vehicle file and each trajectory's CSV file given by a relative path made
    absolute against ``base_dir`` (the scenario file's directory); built-in vehicle names are kept.
    """
    from mjquad.model.catalog import is_builtin

    out = []
    for v in s.vehicles:
        if not is_builtin(v.vehicle) and not Path(v.vehicle).is_absolute():
            v = dataclasses.replace(v, vehicle=str((Path(base_dir) / v.vehicle).resolve()))
        tr = v.trajectory
        if tr is not None and tr.kind == "csv" and tr.file and not Path(tr.file).is_absolute():
            csv = str((Path(base_dir) / tr.file).resolve())
            v = dataclasses.replace(v, trajectory=dataclasses.replace(tr, file=csv))
        out.append(v)
    return dataclasses.replace(s, vehicles=tuple(out))


def _comment_line(text: str) -> str:
    """One TOML comment line: control characters (a newline or tab in a file name, say) are
    written as escapes, since TOML comments may not hold them.
    """
    return "# " + "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


#: An array of numbers as ``tomli_w`` writes it, one element per line (its strings are always
#: quoted and escaped, so a line holding a bare number followed by a comma is an array element).
_NUMBER_ARRAY = re.compile(r"\[\n((?:[ ]*[-+0-9.eEinfa]+,\n)+)[ ]*\]")


def _inline_number_arrays(text: str) -> str:
    """Points on one line (``[0.0, 0.0, 1.0]``); a list of points keeps one point per line."""
    return _NUMBER_ARRAY.sub(lambda m: "[" + ", ".join(x.strip().rstrip(",") for x in m.group(1).splitlines()) + "]", text)


def to_toml(d: Mapping[str, Any], comments: Sequence[str] = ()) -> str:
    """The TOML text of a :meth:`Scenario.to_dict` layout (written by ``tomli_w``, which
    escapes every string; points on one line each), after ``comments``, each a ``#`` line;
    ``tomllib.loads`` gives ``d`` back.
    """
    import tomli_w

    return "".join(_comment_line(c) + "\n" for c in comments) + _inline_number_arrays(tomli_w.dumps(d))
