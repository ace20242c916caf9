"""A flight prepared: a scenario validated, its scene composed and compiled, one controller and
one reference per vehicle made, the controllers' model checked against MuJoCo's, the log's size
checked. Nothing is written; this is what ``mjquad run``, the step API
(:meth:`mjquad.simulation.simulation.Simulation.from_scenario`), the campaigns and the
environments all start from.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np

from mjquad import control
from mjquad.control.base import ControllerContext
from mjquad.control.model_check import MAX_ERROR, hover_model_error
from mjquad.dynamics.envelope import check_trajectory, controller_limit_warnings, trajectory_demand
from mjquad.errors import ConfigError, MjquadError, warn
from mjquad.model.world import World, build_scenario_world
from mjquad.reference.base import Reference, Trajectory
from mjquad.reference.formation import VirtualPointReference
from mjquad.reference.trajectories import reference_for
from mjquad.scenario import Scenario
from mjquad.scenario.validate import check_geometry
from mjquad.scenario.vehicles import is_builtin
from mjquad.simulation.log import check_log_size

__all__ = [
    "DEFAULT_CONTROLLER",
    "Prepared",
    "resolve_controllers",
    "make_controllers",
    "check_controllers",
    "make_references",
    "trajectory_paths",
    "check_envelope",
    "check_model",
    "prepare",
]

#: Controller used when neither the command line nor the scenario names one.
DEFAULT_CONTROLLER = "pd"





@dataclasses.dataclass
class Prepared:
    """A validated, compiled flight ready to simulate."""

    scenario: Scenario
    world: World
    controller_names: tuple[str, ...]
    controllers: list
    references: list[Reference]
    seed: int
    #: the complete parameter values of each vehicle's controller (:func:`mjquad.control.resolve`)
    controller_params: tuple[dict[str, Any], ...] = ()


def resolve_controllers(s: Scenario, override: str | None = None,
                        params: Sequence[str] = ()) -> tuple[tuple[str, ...], tuple[dict[str, Any], ...]]:
    """(names, complete parameter values) of each vehicle's controller.

    ``override`` (``--controller``, a name or a spec such as ``mpc[horizon_s=1.5]``) replaces
    every vehicle's controller entry; otherwise the scenario's entry (name and parameters), then
    :data:`DEFAULT_CONTROLLER`. ``params`` (``--param KEY=VALUE`` or ``CONTROLLER.KEY=VALUE``)
    go on top: untargeted onto every vehicle's controller, targeted only onto that controller's.
    """
    items = [control.parse_param(p) for p in params]
    names, values = [], []
    for i, v in enumerate(s.vehicles):
        if override:
            spec, base, where, key_where = override, {}, "--controller", "controller"
        elif v.controller:
            spec, base, where = v.controller, dict(v.controller_params), f"vehicles[{i}].controller"
            key_where = where
        else:
            spec, base, where, key_where = DEFAULT_CONTROLLER, {}, "controller", "controller"
        name, vals = control.resolve(spec, base, where, key_where=key_where)
        names.append(name)
        values.append(vals)
    for target, k, _ in items:
        if target is not None and target not in names:
            raise ConfigError(f"--param {target}.{k}",
                              f"no vehicle flies {target!r} (this run flies {sorted(set(names))})")
    for i, name in enumerate(names):
        cli = {k: x for target, k, x in items if target in (None, name)}
        try:
            values[i] = control.resolve(name, {**values[i], **cli}, "controller")[1]
        except ConfigError as e:
            if len(set(names)) > 1 and "unknown parameter" in str(e):
                raise ConfigError("", f"{e} (vehicle {s.vehicles[i].name}; "
                                      "--param CONTROLLER.KEY=VALUE sets one controller's)") from None
            raise
    return tuple(names), tuple(values)


def make_controllers(names: Sequence[str], values: Sequence[dict[str, Any]]) -> list:
    """One new controller per vehicle from its name and complete parameter values."""
    return [control.make(n, vals) for n, vals in zip(names, values)]


def check_controllers(s: Scenario, world: World, controllers: Sequence) -> None:
    """Each vehicle's controller against its vehicle and the scenario's rates
    (:meth:`~mjquad.control.base.Controller.check`: a ConfigError, exit 2).
    """
    physics_dt_s = float(world.model.opt.timestep)
    for c, p in zip(controllers, world.vehicles):
        if c is not None:
            c.check(ControllerContext(p, s.control_dt_s, physics_dt_s, world.obstacles))


def make_references(s: Scenario, controllers: Sequence | None = None) -> list[Reference]:
    """One reference per vehicle: its waypoint schedule or trajectory
    (:func:`mjquad.reference.trajectories.reference_for`; a CSV file is read here, a bad one is a
    ConfigError), or its formation virtual point (previewed from the target's own plan when the
    target's controller has one).
    """
    refs: list[Reference] = []
    fm = s.formation
    names = [v.name for v in s.vehicles]
    for i, v in enumerate(s.vehicles):
        if fm is not None and v.name in fm.followers:
            slot = 1 if fm.followers.index(v.name) == 0 else -1
            target = fm.target_of(v.name)
            plan = controllers[names.index(target)].planned_positions if controllers is not None else None
            refs.append(VirtualPointReference(target, fm.spacing_m, slot, v.start, plan))
        else:
            refs.append(reference_for(v, f"vehicles[{i}]"))
    return refs


def trajectory_paths(s: Scenario, refs: Sequence[Reference]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """name → (times [s], positions (K, 3) [m]) of every vehicle with a trajectory, at the
    control ticks of the whole flight (what its controller will be asked to track).
    """
    times = np.arange(round(s.duration_s / s.control_dt_s)) * s.control_dt_s
    return {v.name: (times, r.sample(times)[0]) for v, r in zip(s.vehicles, refs) if isinstance(r, Trajectory)}


#: The field of a trajectory that sets how hard it is flown, by kind (what an envelope error names).
_PACE_FIELD = {"circle": "speed_mps", "lemniscate": "period_s", "csv": "file"}


def check_envelope(s: Scenario, world: World, refs: Sequence[Reference], *, controllers: Sequence,
                   controller_names: Sequence[str]) -> None:
    """Each trajectory against its vehicle's envelope (:func:`mjquad.dynamics.envelope.check_trajectory`:
    an :class:`~mjquad.dynamics.envelope.EnvelopeError`, exit 2), at the control ticks of the flight;
    then against its controller's own tilt limits (:meth:`~mjquad.control.base.Controller.tilt_limits`):
    a warning per limit exceeded, naming the controller, the limit and the first time, also
    recorded in the vehicle's notes (metrics.json); the flight is still flown.
    """
    times = np.arange(round(s.duration_s / s.control_dt_s)) * s.control_dt_s
    notes = list(world.notes) if world.notes else [() for _ in world.vehicles]
    for i, (v, ref) in enumerate(zip(s.vehicles, refs)):
        if not isinstance(ref, Trajectory):
            continue
        p = world.vehicles[i]
        demand = trajectory_demand(ref, times, p.gravity_mps2)
        kind = v.trajectory.kind
        field = _PACE_FIELD.get(kind) or ("speed_mps" if v.trajectory.speed_mps is not None else "segment_times_s")
        check_trajectory(p, demand, where=f"vehicles[{i}].trajectory.{field}", what=f"the {kind}")
        lines = controller_limit_warnings(controllers[i].tilt_limits(), demand, who=f"{v.name} ({controller_names[i]})")
        for line in lines:
            warn(line)
        notes[i] = (*notes[i], *(f"warning: {x}" for x in lines))
    world.notes = tuple(notes)


def check_model(s: Scenario, world: World) -> None:
    """The controllers' hover model of each vehicle against MuJoCo's linearisation of the
    composed scene (:func:`mjquad.control.model_check.hover_model_error`). A mismatch is an
    error for a built-in vehicle (a bug) and a note for a user's file (recorded in the run).
    Skipped when the scenario makes the plant differ from the model on purpose (mass or inertia
    mismatch, rotor lag).
    """
    d = s.disturbances
    if d.mass_scale != 1.0 or d.inertia_scale != 1.0 or d.rotor_time_constant_s > 0.0:
        return
    notes = list(world.notes) if world.notes else [() for _ in world.vehicles]
    for i, v in enumerate(s.vehicles):
        err = hover_model_error(world, i)
        if err <= MAX_ERROR:
            continue
        what = (f"the controllers' hover model differs from MuJoCo's linearisation at hover by {err:.3g} "
                f"(tolerance {MAX_ERROR:g}); check the mass, inertia and actuators")
        if is_builtin(v.vehicle):
            raise MjquadError(f"vehicles[{i}] ({v.vehicle}): {what}")
        notes[i] = (*notes[i], f"warning: {what}")
        warn(f"{v.name} ({v.vehicle}): {what}")
    world.notes = tuple(notes)


def prepare(s: Scenario, controller: str | None = None, seed: int = 0, *, render_size=(640, 480),
            params: Sequence[str] = ()) -> Prepared:
    """Validate, compose and compile; nothing is written. ``controller`` and ``params`` as in
    :func:`resolve_controllers`.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("--seed", f"expected a non-negative integer, got {seed!r}")
    names, values = resolve_controllers(s, controller, params)
    world = build_scenario_world(s, render_size=render_size)
    ctrls = make_controllers(names, values)
    check_controllers(s, world, ctrls)
    refs = make_references(s, ctrls)
    # the largest hull of the scenario's vehicles (conservative when they differ)
    check_geometry(s, max(p.radius_m for p in world.vehicles), max(p.half_height_m for p in world.vehicles),
                   paths=trajectory_paths(s, refs))
    check_envelope(s, world, refs, controllers=ctrls, controller_names=names)
    check_model(s, world)
    check_log_size(s, world, ctrls)  # the log with the controllers' plans
    return Prepared(s, world, names, ctrls, refs, seed, values)
