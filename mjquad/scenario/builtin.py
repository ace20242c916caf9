"""Built-in scenarios: the thesis' flights exactly as thesis §8 defines them, a circle, and a registry.

All fly at the thesis' hover altitude of 1 m and start in stable hover. In the thesis' flights
each waypoint is the reference for 10 s, in order (the same r(t) for every controller); the
circle is a trajectory (:mod:`mjquad.reference.trajectories`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

from mjquad.errors import ConfigError
from mjquad.scenario.files import load_scenario_file
from mjquad.scenario.schema import ANY_CONTROLLER, Formation, Obstacle, Scenario, TrajectorySpec, VehicleSpec

__all__ = [
    "HOVER_ALTITUDE_M",
    "THESIS_DWELL_S",
    "register",
    "names",
    "load_scenario",
    "square",
    "obstacle",
    "formation",
    "CIRCLE_RADIUS_M",
    "CIRCLE_SPEED_MPS",
    "CIRCLE_RAMP_S",
    "CIRCLE_LAPS",
    "circle",
]

#: Hover altitude of all the thesis' flights [m] (thesis §8).
HOVER_ALTITUDE_M = 1.0
#: How long each waypoint is the reference [s] (thesis §8).
THESIS_DWELL_S = 10.0

_REGISTRY: dict[str, Callable[[], Scenario]] = {}


def register(name: str) -> Callable[[Callable[[], Scenario]], Callable[[], Scenario]]:
    """Decorator registering a scenario factory under ``name``; duplicates are rejected."""

    def deco(fn: Callable[[], Scenario]) -> Callable[[], Scenario]:
        if name in _REGISTRY:
            raise ValueError(f"scenario {name!r} is already registered")
        _REGISTRY[name] = fn
        return fn

    return deco


def names() -> list[str]:
    """The names of the registered scenarios, sorted."""
    return sorted(_REGISTRY)


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a TOML scenario file by path."""
    if name_or_path in _REGISTRY:
        return _REGISTRY[name_or_path]()
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return load_scenario_file(p)
    raise ConfigError("scenario", f"unknown scenario {name_or_path!r}; expected one of {names()} or a .toml file")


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
