"""Scenarios as data: frozen dataclasses, checked when they are made (:mod:`mjquad.scenario.validate`).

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
- ``[[obstacles]]``: a vertical cylinder on the floor, ``center`` (x, y) [m], ``radius`` [m], ``height``
  [m] (optional, 2 m); or an oriented box, ``shape = "box"``, ``center`` (x, y, z) [m], ``half_size``
  (h_x, h_y, h_z) [m], ``yaw_deg`` [deg] (optional, 0) (:mod:`mjquad.scenario.geometry`);
- ``[[gates]]`` (optional): the openings each vehicle with its own reference is to fly through, in
  order: ``center`` (x, y, z) [m], ``yaw_deg`` [deg] (the direction flown through), ``width`` and
  ``height`` [m] of the opening (:class:`~mjquad.scenario.geometry.Gate`; a gate's frame is
  obstacles like any other);
- ``[formation]`` (optional): ``leader``, ``followers``, ``spacing_m``, ``targets`` (optional
  table follower → vehicle whose measured state places its virtual point; default the leader);
- ``[disturbances]`` (optional, all off by default): see :mod:`mjquad.scenario.disturbances`;
- ``[timing]`` (optional, no delays by default): control and sensor latency, see :mod:`mjquad.scenario.timing`;
- ``thesis_figures`` (optional table, controller name → number): the flight reproduces figures of
  the thesis' chapter 8, and this numbers them: ``{ pd = 1, "*" = 5 }`` titles the square's
  figures Fig. 8.1–8.4 when ``pd`` flies it and Fig. 8.5–8.8 for any other controller (``"*"``).
  A flight without it (every user's own) has plainly titled figures keyed by their file names
  (docs/figures.md).

Structural checks (keys, types, lengths, signs, rates) run when a dataclass is made and need
nothing but its values (:mod:`mjquad.scenario.validate`); a file is read by
:mod:`mjquad.scenario.files`. Geometric checks that need the vehicle's size (a start inside an obstacle, two vehicles
closer than their size, formation slots closer than two hull radii plus a margin) are in
:func:`check_geometry`, called once the model is compiled and the vehicle radius has been read
back from the MJCF.

Limits (argued where they are defined, :mod:`mjquad.scenario.limits`): the physics step from
:data:`MIN_PHYSICS_DT_S` to :data:`MAX_PHYSICS_DT_S`, the control period at most
:data:`MAX_CONTROL_DT_S`; the log a flight keeps in memory at most :data:`MAX_LOG_BYTES`
(estimated by :func:`log_size_bytes`); formation targets without cycles, spacing from
:func:`min_formation_spacing_m` to :func:`max_formation_spacing_m`; scenario and vehicle names
plain file-name components of at most :data:`MAX_NAME_LENGTH` characters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from mjquad.errors import ConfigError
from mjquad.scenario.disturbances import Disturbances
from mjquad.scenario.geometry import BoxObstacle, Gate, Obstacle
from mjquad.scenario.limits import TRAJECTORY_KEYS, control_substeps
from mjquad.scenario.timing import Timing
from mjquad.scenario.validate import validate

__all__ = [
    "DEFAULT_PHYSICS_DT_S",
    "DEFAULT_CONTROL_DT_S",
    "ANY_CONTROLLER",
    "DEFAULT_REACH_TOLERANCE_M",
    "Obstacle",
    "BoxObstacle",
    "Gate",
    "TrajectorySpec",
    "VehicleSpec",
    "Formation",
    "Scenario",
    "controller_entry",
]

#: Default physics step [s] (500 Hz).
DEFAULT_PHYSICS_DT_S = 0.002


#: Default control period [s] (50 Hz).
DEFAULT_CONTROL_DT_S = 0.02


#: The key of ``thesis_figures`` that stands for any controller not named there.
ANY_CONTROLLER = "*"


#: Default distance [m] within which a waypoint counts as reached while it is active.
DEFAULT_REACH_TOLERANCE_M = 0.15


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
        vehicle: a built-in vehicle's name or the path of an MJCF file (see :mod:`mjquad.scenario.vehicles`);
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
            virtual point (the thesis: the nearest one; in the triangle, the leader).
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
    #: Vertical cylinders (:class:`Obstacle`) and oriented boxes (:class:`BoxObstacle`), in any order.
    obstacles: tuple[Obstacle | BoxObstacle, ...] = ()
    formation: Formation | None = None
    physics_dt_s: float = DEFAULT_PHYSICS_DT_S
    control_dt_s: float = DEFAULT_CONTROL_DT_S
    reach_tolerance_m: float = DEFAULT_REACH_TOLERANCE_M
    disturbances: Disturbances = Disturbances()
    #: The delays a real computer adds (:mod:`mjquad.scenario.timing`); none by default.
    timing: Timing = Timing()
    #: The thesis' figure number (8.N: N) of this flight's first figure, per controller name
    #: (``"*"``: any other controller); empty for a flight that is not one of the thesis'.
    thesis_figures: tuple[tuple[str, int], ...] = ()
    #: The values a parameterised built-in was made with (``agile-circle[speed_mps=3]``:
    #: ``(("speed_mps", 3.0),)``), a record for the campaign's tables; empty for any other.
    parameters: tuple[tuple[str, float], ...] = ()
    #: The openings to fly through in order (:class:`Gate`; a course), scored per vehicle with its
    #: own reference (:mod:`mjquad.flight.metrics`); empty for any other scenario.
    gates: tuple[Gate, ...] = ()

    def __post_init__(self) -> None:
        for k, x in self.parameters:  # a record only: names and finite numbers (TOML: [parameters])
            if not (isinstance(k, str) and k.isidentifier() and isinstance(x, (int, float)) and not isinstance(x, bool)
                    and math.isfinite(x)):
                raise ConfigError(f"parameters.{k}", f"expected a finite number, got {x!r}")
        for i, v in enumerate(self.vehicles):  # the one check that needs the class (validate.py does not import it)
            tr = getattr(v, "trajectory", None)
            if tr is not None and not isinstance(tr, TrajectorySpec):
                raise ConfigError(f"vehicles[{i}].trajectory", f"expected a TrajectorySpec, got {type(tr).__name__}")
        validate(self)

    def first_thesis_figure(self, controller: str) -> int | None:
        """N of the thesis' Fig. 8.N that this flight's first figure reproduces when ``controller``
        flies it, or None: its figures are not the thesis'.
        """
        table = dict(self.thesis_figures)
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
            out["obstacles"] = [o.to_dict() for o in self.obstacles]
        if self.gates:
            out["gates"] = [g.to_dict() for g in self.gates]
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
        if self.timing.any_on:
            out["timing"] = self.timing.to_dict()
        if self.thesis_figures:
            out["thesis_figures"] = dict(self.thesis_figures)
        if self.parameters:
            out["parameters"] = dict(self.parameters)
        return out


def controller_entry(name: str, params: Any = ()) -> str | dict[str, Any]:
    """The TOML ``controller`` value of a vehicle: its name alone, or the table ``{ name = …, key
    = value, … }`` (a parameter set to None is left out: None is every optional one's default).
    """
    items = dict(params)
    if not items:
        return name
    return {"name": name, **{k: list(v) if isinstance(v, tuple) else v for k, v in items.items() if v is not None}}
