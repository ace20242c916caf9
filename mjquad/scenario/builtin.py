"""Built-in scenarios: the thesis' flights exactly as thesis §8 defines them, a circle, the agile
benchmark (``agile-circle``, ``agile-lemniscate``: a speed parameter, gusty wind), the cluttered
benchmark (``forest``: a layout seed; ``gates``: a course of three gates), and a registry.

All fly at the thesis' hover altitude of 1 m and start in stable hover. In the thesis' flights
each waypoint is the reference for 10 s, in order (the same r(t) for every controller); the
circle and the agile scenarios are trajectories (:mod:`mjquad.reference.trajectories`).

**Parameterised built-ins.** A scenario registered with parameters (:class:`ScenarioParameter`)
is loaded by name, with its defaults, or by a spec in the controllers' bracket syntax
(:mod:`mjquad.scenario.specs`): ``load_scenario("agile-circle[speed_mps=3]")``. The scenario
records every value it was made with (``Scenario.parameters``) and is named after the values
given, ``agile-circle-speed_mps-3`` (:func:`scenario_name`: a directory-safe name); an unknown
parameter or a bad value is a one-line ConfigError naming it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Callable, Mapping

from mjquad.errors import ConfigError
from mjquad.scenario.disturbances import Disturbances
from mjquad.scenario.files import load_scenario_file
from mjquad.scenario.schema import ANY_CONTROLLER, Formation, Obstacle, Scenario, TrajectorySpec, VehicleSpec
from mjquad.scenario.specs import format_value, parse_spec

__all__ = [
    "HOVER_ALTITUDE_M",
    "THESIS_DWELL_S",
    "ScenarioParameter",
    "register",
    "names",
    "parameters",
    "value_text",
    "scenario_name",
    "scenario_spec",
    "split_scenario_spec",
    "load_scenario",
    "square",
    "obstacle",
    "formation",
    "CIRCLE_RADIUS_M",
    "CIRCLE_SPEED_MPS",
    "CIRCLE_RAMP_S",
    "CIRCLE_LAPS",
    "circle",
    "AGILE_SETTLING_S",
    "AGILE_DEFAULT_SPEED_MPS",
    "AGILE_MIN_SPEED_MPS",
    "AGILE_MAX_SPEED_MPS",
    "AGILE_RAMP_S",
    "AGILE_REACH_TOLERANCE_M",
    "AGILE_WIND_MPS",
    "AGILE_GUST_STD_MPS",
    "AGILE_GUST_TIME_CONSTANT_S",
    "AGILE_CIRCLE_RADIUS_M",
    "AGILE_CIRCLE_LAPS",
    "AGILE_LEMNISCATE_SIZE_M",
    "AGILE_LEMNISCATE_LAPS",
    "GERONO_ARC_PER_SIZE",
    "agile_disturbances",
    "agile_duration_s",
    "agile_circle",
    "agile_lemniscate",
    "FOREST_DURATION_S",
    "FOREST_LAYOUTS",
    "forest",
    "GATES_SETTLING_S",
    "gates",
]

#: Hover altitude of all the thesis' flights [m] (thesis §8).
HOVER_ALTITUDE_M = 1.0
#: How long each waypoint is the reference [s] (thesis §8).
THESIS_DWELL_S = 10.0



@dataclasses.dataclass(frozen=True)
class ScenarioParameter:
    """A parameter of a parameterised built-in scenario (a keyword of its factory).

    Attributes:
        name: the keyword, with its unit suffix (``speed_mps``).
        default: the value when the spec does not give one.
        low, high: the values allowed, both included.
        doc: what it sets (one line).
        ordered: whether its values are a quantity to plot results against (a speed), or only
            labels of variants to pool (a layout seed: ``forest[layout=3]``).
    """

    name: str
    default: float
    low: float
    high: float
    doc: str
    ordered: bool = True


_REGISTRY: dict[str, Callable[..., Scenario]] = {}
_PARAMETERS: dict[str, tuple[ScenarioParameter, ...]] = {}


def register(name: str, parameters: tuple[ScenarioParameter, ...] = ()) -> Callable[[Callable[..., Scenario]], Callable[..., Scenario]]:
    """Decorator registering a scenario factory under ``name``; duplicates are rejected. With
    ``parameters`` the factory takes each as a keyword argument (floats, checked against their
    bounds by :func:`load_scenario`).
    """

    def deco(fn: Callable[..., Scenario]) -> Callable[..., Scenario]:
        if name in _REGISTRY:
            raise ValueError(f"scenario {name!r} is already registered")
        _REGISTRY[name] = fn
        _PARAMETERS[name] = tuple(parameters)
        return fn

    return deco


def names() -> list[str]:
    """The names of the registered scenarios, sorted."""
    return sorted(_REGISTRY)


def parameters(name: str) -> tuple[ScenarioParameter, ...]:
    """The parameters of built-in scenario ``name`` (empty for a fixed one or an unknown name)."""
    return _PARAMETERS.get(name, ())


def value_text(x: Any) -> str:
    """A parameter value as names and specs write it: a number as the shortest text that reads
    back as the same float, without a trailing ``.0`` (``3``, ``2.5``, ``1e-05``); anything else
    in spec syntax (:func:`~mjquad.scenario.specs.format_value`, for the message that refuses it).
    """
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return format_value(x)
    t = repr(float(x))
    return t[:-2] if t.endswith(".0") else t


def scenario_name(name: str, values: Mapping[str, float]) -> str:
    """The directory-safe name of a parameterised scenario: ``agile-circle-speed_mps-3`` (the
    values given in its spec, in order; the plain name without any).
    """
    return "-".join([name, *(f"{k}-{value_text(v)}" for k, v in values.items())])


def scenario_spec(name: str, values: Mapping[str, float]) -> str:
    """The spec that loads it: ``agile-circle[speed_mps=3]`` (the plain name without values)."""
    if not values:
        return name
    return f"{name}[" + ",".join(f"{k}={value_text(v)}" for k, v in values.items()) + "]"


def split_scenario_spec(text: str, where: str = "scenario") -> tuple[str, dict[str, Any]] | None:
    """``"agile-circle[speed_mps=3]"`` → ``("agile-circle", {"speed_mps": 3})`` for a built-in
    name (with or without brackets); None for anything else (a file's path). Only the syntax:
    :func:`load_scenario` checks the keys and values.
    """
    if text in _REGISTRY:
        return text, {}
    head, bracket, _ = text.partition("[")
    if not bracket or head.strip() not in _REGISTRY:
        return None
    try:
        return parse_spec(text, where)
    except ConfigError as e:
        if e.field != where:  # a key given twice: its own message
            raise
        raise ConfigError(where, f"expected a scenario spec such as agile-circle[speed_mps=3], got {text!r}") from None


def _values(name: str, given: Mapping[str, Any], where: str) -> dict[str, float]:
    """Every parameter's value: the given ones checked (known, numbers within bounds), the
    defaults for the rest.
    """
    params = {p.name: p for p in parameters(name)}
    for k, x in given.items():
        if k not in params:
            known = f"expected one of {', '.join(params)}" if params else "it takes none"
            raise ConfigError(f"{where} {name}.{k}", f"unknown parameter of scenario {name!r}; {known}")
        p = params[k]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not p.low <= x <= p.high:
            raise ConfigError(f"{where} {name}.{k}", f"expected a number from {p.low:g} to {p.high:g}, got {x!r}")
    return {k: float(given.get(k, p.default)) for k, p in params.items()}


def load_scenario(name_or_path: str, where: str = "scenario") -> Scenario:
    """A built-in scenario by name or spec (``agile-circle[speed_mps=3]``, see the module
    docstring), or a TOML scenario file by path; ``where`` names the option in a ConfigError.
    """
    parsed = split_scenario_spec(name_or_path, where)
    if parsed is not None:
        name, given = parsed
        values = _values(name, given, where)
        s = _REGISTRY[name](**values)
        if not values:
            return s
        return dataclasses.replace(s, name=scenario_name(name, {k: values[k] for k in given}), parameters=tuple(values.items()))
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return load_scenario_file(p)
    raise ConfigError(where, f"unknown scenario {name_or_path!r}; expected one of {names()} or a .toml file")


def _z(*xy: tuple[float, float]) -> tuple[tuple[float, float, float], ...]:
    return tuple((float(x), float(y), HOVER_ALTITUDE_M) for x, y in xy)


@register("square")
def square() -> Scenario:
    """Thesis §8.1/8.2: start (0, 0), the square (-2,-2), (-2,2), (2,2), (2,-2), (-2,-2); 50 s."""
    wps = _z((-2, -2), (-2, 2), (2, 2), (2, -2), (-2, -2))
    return Scenario(
        name="square",
        duration_s=THESIS_DWELL_S * len(wps),
        vehicles=(VehicleSpec("uav1", (0.0, 0.0, HOVER_ALTITUDE_M), wps, THESIS_DWELL_S),),
        thesis_figures=(("pd", 1), (ANY_CONTROLLER, 5)),  # Figs 8.1-8.4 with the PD, 8.5-8.8 with an MPC
    )


@register("obstacle")
def obstacle() -> Scenario:
    """Thesis §8.3: start (-3, 0), goal (2, 0), cylinder R0 = 0.15 m at (0, 0); 20 s, head-on."""
    return Scenario(
        name="obstacle",
        duration_s=20.0,
        vehicles=(VehicleSpec("uav1", (-3.0, 0.0, HOVER_ALTITUDE_M), _z((2, 0)), 20.0),),
        obstacles=(Obstacle((0.0, 0.0), 0.15, 2.0),),
        thesis_figures=((ANY_CONTROLLER, 9),),  # Figs 8.9-8.12
    )


@register("formation")
def formation() -> Scenario:
    """The thesis' triangle: the leader starts at (2, 0) and its five waypoints are (2, 0), (3, -2),
    (2, 2), (1, 0), (0, 0), so its reference is x = 2, 3, 2, 1, 0 and y = 0, -2, 2, 0, 0; two
    followers at l_d = 1.3 m, whose virtual points (yaw 0) are then x' = 0.87, 1.87, 0.87, -0.13,
    -1.13 and y' = y +- 0.65.

    The followers start on their virtual points for the leader's start, which is also its first
    waypoint: (2 - 1.3*sqrt(3)/2, +-0.65) = (0.874, +-0.65).
    """
    ld = 1.3
    start = (2.0, 0.0)
    back = start[0] - ld * 3**0.5 / 2
    wps = _z((2, 0), (3, -2), (2, 2), (1, 0), (0, 0))
    return Scenario(
        name="formation",
        duration_s=THESIS_DWELL_S * len(wps),
        vehicles=(
            VehicleSpec("uav1", (*start, HOVER_ALTITUDE_M), wps, THESIS_DWELL_S),
            VehicleSpec("uav2", (back, start[1] + ld / 2, HOVER_ALTITUDE_M)),
            VehicleSpec("uav3", (back, start[1] - ld / 2, HOVER_ALTITUDE_M)),
        ),
        formation=Formation(leader="uav1", followers=("uav2", "uav3"), spacing_m=ld),
        thesis_figures=((ANY_CONTROLLER, 13),),  # Figs 8.13-8.23
    )


#: The built-in circle [m, m/s, s]: 1 m/s on a 1 m radius (a centripetal acceleration of
#: 1 m/s², a tilt of 5.8°, inside both controllers' 10° tilt limits), reached over a 2 s
#: start-up ramp from hover, then three laps of 2π s each.
CIRCLE_RADIUS_M = 1.0
CIRCLE_SPEED_MPS = 1.0
CIRCLE_RAMP_S = 2.0
CIRCLE_LAPS = 3


@register("circle")
def circle() -> Scenario:
    """A 1 m/s circle of radius 1 m about (0, 0) at 1 m altitude, counter-clockwise, starting
    at rest at (1, 0) with a 2 s start-up ramp; three laps (about 21 s), then 2 s more.
    """
    period = 2.0 * math.pi * CIRCLE_RADIUS_M / CIRCLE_SPEED_MPS
    traj = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=CIRCLE_RADIUS_M, speed_mps=CIRCLE_SPEED_MPS,
                          altitude_m=HOVER_ALTITUDE_M, ramp_s=CIRCLE_RAMP_S)
    return Scenario(
        name="circle",
        duration_s=float(math.ceil(CIRCLE_RAMP_S + CIRCLE_LAPS * period)) + 2.0,
        vehicles=(VehicleSpec("uav1", (CIRCLE_RADIUS_M, 0.0, HOVER_ALTITUDE_M), trajectory=traj),),
    )


# =========================================================================== the agile benchmark
# Two curves flown at a speed the spec sets, in gusty wind; the tracking error after the settling
# time scores them (mjquad.flight.metrics). docs/benchmark.md runs them over a range of speeds.

#: The settling time of the tracking metrics [s]: mjquad.flight.metrics.TRACKING_SETTLING_S
#: (the scenario layer does not import the flight layer; tests/test_agile.py checks they agree).
AGILE_SETTLING_S = 5.0
#: The default speed [m/s]. Once the wind is on, the rotor drag acts on the air-relative velocity
#: (mjquad.scenario.disturbances), so the vehicle's own speed is a push against its motion that
#: grows with the speed: on the 2 m circle at 1 m/s, the centripetal 0.5 m/s² (2.9°) and at most
#: (1 + 0.6 m/s)/2.8 s = 0.57 m/s² of drag (3.3°) with a 2σ gust against the motion, 0.76 m/s² or
#: 4.4° together: inside the 70 % of the 10° tilt limit that the MPCs leave to a trajectory's
#: feed-forward (mjquad.control.mpc_params). 1 m/s is the speed the thesis' tilt budget covers
#: with room; the speed sweep goes on from there.
AGILE_DEFAULT_SPEED_MPS = 1.0
#: The smallest speed a spec may ask [m/s]: below 0.1 m/s a lap of the 2 m circle takes over two
#: minutes, a hover test rather than a point of a speed sweep.
AGILE_MIN_SPEED_MPS = 0.1
#: The largest speed a spec may ask [m/s]: at 10 m/s the 2 m circle asks 50 m/s² across the
#: path, more than the strongest built-in vehicle (heavy-x, thrust/weight 4.0) can give even
#: with all its thrust horizontal at level flight, g·√(4² − 1) = 38 m/s² (8.7 m/s on 2 m). A
#: larger value is a typo, not a benchmark point.
AGILE_MAX_SPEED_MPS = 10.0
#: The start-up ramp [s]: the speed rises from rest as a smoothstep over 2 s (the circle
#: built-in's), a tangential acceleration of at most 1.5·v/2 s = 0.75·v per second, over 3 s
#: before the settling time, 1.8 of the PD's 1.7 s position time constants.
AGILE_RAMP_S = 2.0
#: Tracking tolerance [m] (``reach_tolerance_m``): a run succeeds when its tracking error after
#: the settling time stays within it (mjquad.flight.metrics.success): 0.3 m is 15 % of the
#: circle's radius and twice the waypoint tolerance, room for the gusts' push (below) on a
#: controller that tracks, and well under the 2 m radius a controller that cuts the curve misses by.
AGILE_REACH_TOLERANCE_M = 0.3
#: Steady wind [m/s]: none. A steady wind is a constant trim (1 m/s takes 0.36 m/s², 2.1° of tilt,
#: to hold against at the AR.Drone's 2.8 s drift time constant) that is the same at every speed;
#: what an agile benchmark measures is what grows with the speed, and the rotor drag on the
#: vehicle's own motion, which the gusts switch on, does: 1.8 m/s² at 5 m/s. Measured, seed 0
#: (gusts only): pd 0.20/0.33/0.52 m at 0.5/1/2 m/s, se3 0.04/0.06/0.11 m; with 1 m/s of steady wind
#: on top pd is at 0.43 m already at 0.5 m/s, and no controller without integral action passes
#: anywhere, a benchmark that says nothing about speed.
AGILE_WIND_MPS = (0.0, 0.0, 0.0)
#: Gusts on top [m/s, s]: each component an Ornstein–Uhlenbeck process of σ = 0.3 m/s (the
#: README's windy campaign's), 95 % of the time within ±0.6 m/s, another ±1.2° of tilt, with a
#: 2 s correlation time (the disturbances' default): the gusts change over about one position
#: time constant, so a controller must reject them, not only trim for the mean.
AGILE_GUST_STD_MPS = 0.3
AGILE_GUST_TIME_CONSTANT_S = 2.0
#: The circle's radius [m]: at 3 m/s it asks 4.5 m/s², a tilt of 24.6°; at 5 m/s 12.5 m/s², 52°,
#: which heavy-x flies (41 % of its thrust) and ardrone's envelope refuses (83 % of its thrust,
#: mjquad.dynamics.envelope): the sweep ends at each vehicle's envelope.
AGILE_CIRCLE_RADIUS_M = 2.0
#: Laps after the settling time: two of the circle (2 × 12.6 m = 25.1 m of path) and one of the
#: lemniscate (27.4 m), about the same path length scored at every speed (31 s and 33 s of
#: flight at 1 m/s).
AGILE_CIRCLE_LAPS = 2
AGILE_LEMNISCATE_LAPS = 1
#: The lemniscate of Gerono's length over its half-length a: ∫₀^{2π} √(cos²φ + cos²2φ) dφ
#: (x = a sin φ, y = (a/2) sin 2φ), by the trapezoid rule on 720 points: the integrand is
#: analytic and 2π-periodic (never zero: cos φ = 0 makes cos 2φ = −1), so the rule converges
#: geometrically and 720 points give it to rounding (≈ 6.0972).
_ARC_POINTS = 720
GERONO_ARC_PER_SIZE = sum(math.hypot(math.cos(2.0 * math.pi * k / _ARC_POINTS), math.cos(4.0 * math.pi * k / _ARC_POINTS))
                          for k in range(_ARC_POINTS)) * 2.0 * math.pi / _ARC_POINTS
#: The lemniscate's half-length a [m]: flown at a mean speed v (one figure-eight in L/v, L =
#: 6.097·a) its largest acceleration is 2.125·(2π/6.097)²·v²/a = 2.257·v²/a (at the lobes' ends),
#: so a = 4.5 m asks 1.003·v²/R of the 2 m circle at the same speed: the two curves ask the same
#: peak tilt at the same speed and differ in that the lemniscate's curvature and speed change along
#: it (its speed peaks at 1.46 × the mean, at the crossing). It spans ±4.5 m by ±2.25 m.
AGILE_LEMNISCATE_SIZE_M = 4.5

_SPEED = (ScenarioParameter("speed_mps", AGILE_DEFAULT_SPEED_MPS, AGILE_MIN_SPEED_MPS, AGILE_MAX_SPEED_MPS,
                            "speed along the curve once at speed (the lemniscate: its mean speed) [m/s]"),)


def agile_disturbances() -> Disturbances:
    """The agile scenarios' wind: gusts of :data:`AGILE_GUST_STD_MPS` (:data:`AGILE_WIND_MPS` steady: none)."""
    return Disturbances(wind_mps=AGILE_WIND_MPS, gust_std_mps=AGILE_GUST_STD_MPS, gust_time_constant_s=AGILE_GUST_TIME_CONSTANT_S)


def agile_duration_s(lap_s: float, laps: int) -> float:
    """The settling time, then ``laps`` laps of ``lap_s`` [s], rounded up to a whole second."""
    return float(math.ceil(AGILE_SETTLING_S + laps * lap_s))


@register("agile-circle", _SPEED)
def agile_circle(speed_mps: float = AGILE_DEFAULT_SPEED_MPS) -> Scenario:
    """The 2 m circle about (0, 0) at 1 m altitude, counter-clockwise at ``speed_mps``, from rest
    at (2, 0) over a 2 s ramp, in gusty wind; the settling time, then two laps.
    """
    lap_s = 2.0 * math.pi * AGILE_CIRCLE_RADIUS_M / speed_mps
    traj = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=AGILE_CIRCLE_RADIUS_M, speed_mps=speed_mps,
                          altitude_m=HOVER_ALTITUDE_M, ramp_s=AGILE_RAMP_S)
    return Scenario(
        name="agile-circle",
        duration_s=agile_duration_s(lap_s, AGILE_CIRCLE_LAPS),
        vehicles=(VehicleSpec("uav1", (AGILE_CIRCLE_RADIUS_M, 0.0, HOVER_ALTITUDE_M), trajectory=traj),),
        reach_tolerance_m=AGILE_REACH_TOLERANCE_M,
        disturbances=agile_disturbances(),
        parameters=(("speed_mps", float(speed_mps)),),
    )


@register("agile-lemniscate", _SPEED)
def agile_lemniscate(speed_mps: float = AGILE_DEFAULT_SPEED_MPS) -> Scenario:
    """The figure-eight of half-length 4.5 m about (0, 0) at 1 m altitude, one figure-eight in
    its length over ``speed_mps`` (the mean speed), from rest at the crossing over a 2 s ramp, in
    gusty wind; the settling time, then one figure-eight.
    """
    period_s = GERONO_ARC_PER_SIZE * AGILE_LEMNISCATE_SIZE_M / speed_mps
    traj = TrajectorySpec(kind="lemniscate", center_m=(0.0, 0.0), size_m=AGILE_LEMNISCATE_SIZE_M, period_s=period_s,
                          altitude_m=HOVER_ALTITUDE_M, ramp_s=AGILE_RAMP_S)
    return Scenario(
        name="agile-lemniscate",
        duration_s=agile_duration_s(period_s, AGILE_LEMNISCATE_LAPS),
        vehicles=(VehicleSpec("uav1", (0.0, 0.0, HOVER_ALTITUDE_M), trajectory=traj),),
        reach_tolerance_m=AGILE_REACH_TOLERANCE_M,
        disturbances=agile_disturbances(),
        parameters=(("speed_mps", float(speed_mps)),),
    )


# =========================================================================== the cluttered benchmark
# A forest of cylinders drawn from a layout seed, with a corridor checked when drawn
# (mjquad.scenario.forest); docs/benchmark.md#the-forest runs it over ten layouts.

#: The flight's length [s]: the 9 m from the start to the goal at the sampling planners' 1 m/s
#: cruise speed, twice over for the detours and the start, plus the 7 s of settling a slower
#: controller (the thesis' MPC at its 6° tilt limit) needs.
FOREST_DURATION_S = 25.0
#: The largest layout seed a spec may ask [-] (any integer from 0 draws a field; a bound keeps a
#: typo out of a sweep).
FOREST_LAYOUTS = 999


@register("forest", (ScenarioParameter("layout", 0.0, 0.0, float(FOREST_LAYOUTS),
                                       "the layout seed the trees are drawn from (an integer)", ordered=False),))
def forest(layout: float = 0.0) -> Scenario:
    """16 trees of 0.1–0.3 m radius in the 6 m field about (0, 0), drawn from ``layout`` with a
    corridor three hull diameters wide (mjquad.scenario.forest); from (-4.5, 0) to the goal
    (4.5, 0) at 1 m altitude, 25 s.
    """
    from mjquad.scenario.forest import FOREST_GOAL_M, FOREST_START_M, forest_layout

    if float(layout) != int(layout):
        raise ConfigError("scenario forest.layout", f"expected an integer from 0 to {FOREST_LAYOUTS}, got {layout!r}")
    f = forest_layout(int(layout))
    return Scenario(
        name="forest",
        duration_s=FOREST_DURATION_S,
        vehicles=(VehicleSpec("uav1", FOREST_START_M, (FOREST_GOAL_M,), FOREST_DURATION_S),),
        obstacles=f.trees,
        parameters=(("layout", float(layout)),),
    )


#: The time after the reference's end [s] within which the goal is to be reached: the reference
#: ends at rest on the goal, and a planner that lags it (the sampling planners fly at most their
#: 1 m/s cruise speed) arrives later; 5 s is three of the thesis' 1.7 s position time constants
#: (mjquad.flight.metrics.TRACKING_SETTLING_S's argument) for the slowest controller to settle
#: within the goal's tolerance, with room.
GATES_SETTLING_S = 5.0


@register("gates")
def gates() -> Scenario:
    """Three gates at different heights and yaws (mjquad.scenario.gates), each a frame of four
    boxes about a 1.6 m square opening, from (-4.5, 0, 1) to the goal (4.5, 0, 1): a minimum-snap
    reference through each gate's centre along its normal, then the settling time.
    """
    from mjquad.scenario.gates import GATES_SPEED_MPS, GATES_START_M, course_gates, course_obstacles, course_waypoints

    gs = course_gates()
    wps = course_waypoints(gs)
    knots = (GATES_START_M, *wps)
    span_s = sum(math.dist(a, b) for a, b in zip(knots[:-1], knots[1:])) / GATES_SPEED_MPS  # min_snap_segment_times' sum
    traj = TrajectorySpec(kind="min-snap", speed_mps=GATES_SPEED_MPS)
    return Scenario(
        name="gates",
        duration_s=float(math.ceil(span_s + GATES_SETTLING_S)),
        vehicles=(VehicleSpec("uav1", GATES_START_M, wps, trajectory=traj),),
        obstacles=course_obstacles(gs),
        gates=gs,
    )
