"""What to fly: the scenario schema (frozen dataclasses, checked when made), the limits it is
checked against, formation geometry, scenario files (TOML in and out), controller spec syntax,
the vehicles a scenario can name, disturbances, and the built-in scenarios.

Modules, bottom up: :mod:`~mjquad.scenario.limits`, :mod:`~mjquad.scenario.specs`,
:mod:`~mjquad.scenario.vehicles`, :mod:`~mjquad.scenario.disturbances`, :mod:`~mjquad.scenario.timing`,
:mod:`~mjquad.scenario.formation`, :mod:`~mjquad.scenario.geometry`, :mod:`~mjquad.scenario.validate`,
:mod:`~mjquad.scenario.schema`, :mod:`~mjquad.scenario.files`, :mod:`~mjquad.scenario.builtin` (and the
fields it draws, :mod:`~mjquad.scenario.forest`, :mod:`~mjquad.scenario.gates`).
"""

from mjquad.scenario.builtin import load_scenario
from mjquad.scenario.disturbances import Disturbances
from mjquad.scenario.files import load_scenario_file, scenario_from_dict, to_toml
from mjquad.scenario.schema import (
    ANY_CONTROLLER,
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_DT_S,
    DEFAULT_REACH_TOLERANCE_M,
    BoxObstacle,
    Formation,
    Gate,
    Obstacle,
    Scenario,
    TrajectorySpec,
    VehicleSpec,
)
from mjquad.scenario.timing import Timing

__all__ = [
    "ANY_CONTROLLER", "DEFAULT_CONTROL_DT_S", "DEFAULT_PHYSICS_DT_S", "DEFAULT_REACH_TOLERANCE_M", "Disturbances", "Formation",
    "BoxObstacle", "Gate", "Obstacle", "Scenario", "Timing", "TrajectorySpec", "VehicleSpec", "load_scenario", "load_scenario_file",
    "scenario_from_dict", "to_toml",
]
