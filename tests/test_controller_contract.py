"""The controller contract, checked over every registered controller (``control.names()``).

As dm_control's ``suite_test.py`` runs the same invariants over every task, these run over every
controller, so a new one (a built-in or a plugin's) is held to them without a test of its own:

- ``reset`` clears all state: after a flight, a reset and the same inputs give bit-identical
  outputs, and so does a fresh instance;
- ``compute`` (and ``inner`` for inner-loop controllers) returns a finite Command within what
  the vehicle's rotors can produce, or RotorThrusts each within its actuator's ctrlrange, on a
  few states around the reference;
- ``stats()`` is JSON-serialisable;
- parameters round-trip: resolved values → dataclasses → the same values; resolved values →
  spec string → the same values; creating from the resolved values is creating from defaults;
- an unknown key, or a value out of its declared bounds, is a one-line ConfigError naming
  ``controller.<key>``.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from mjquad import control
from mjquad.control import params as P
from mjquad.control.base import Command, ControllerContext, RotorThrusts
from mjquad.dynamics.plant import VehicleState
from mjquad.errors import ConfigError
from mjquad.reference.base import WaypointSchedule
from mjquad.scenario import Obstacle
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

NAMES = control.names()
CONTROL_DT_S = 0.02
PHYSICS_DT_S = 0.002
#: Physics steps between control ticks (the scenario's default rates).
SUBSTEPS = round(CONTROL_DT_S / PHYSICS_DT_S)
GOAL = (2.0, 0.0, 1.0)
#: An obstacle off the straight line to GOAL, within the MPCs' 2 s preview: obstacle-mpc's rows
#: and penalty are exercised, and none of the states below is inside it.
OBSTACLE = Obstacle(center=(1.2, 0.3), radius=0.15)


@pytest.fixture(scope="module")
def vehicle():
    """The shipped vehicle as read back from the compiled MJCF (mass, inertia, allocation)."""
    return prepare(scenarios.load_scenario("square"), "pd").world.vehicles[0]


def context(vp) -> ControllerContext:
    return ControllerContext(vp, CONTROL_DT_S, PHYSICS_DT_S, (OBSTACLE,), np.random.default_rng(0))


def state(pos, vel=(0, 0, 0), euler=(0, 0, 0), rates=(0, 0, 0)) -> VehicleState:
    phi, theta, psi = euler
    # w-first quaternion of the Z-Y-X Euler angles
    cy, sy, cp, sp, cr, sr = (f(a / 2) for a in (psi, theta, phi) for f in (math.cos, math.sin))
    quat = np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
    pos, vel, euler, rates = (np.array(v, dtype=float) for v in (pos, vel, euler, rates))
    return VehicleState(pos, vel, euler, rates, rates.copy(), quat)


#: States around the reference: at rest on the start, offset with velocity, tilted 5° with
#: rates, yawed 30°, and 0.5 m below and behind. Tilts stay within 10° and rates within 1 rad/s,
#: where the hover thrust / cos of the tilt stays within the rotors' capacity.
STATES = [
    state((0, 0, 1)),
    state((0.5, -0.4, 1.3), vel=(0.8, 0.2, -0.3)),
    state((0.2, 0.1, 0.9), euler=(math.radians(5), math.radians(-4), 0.1), rates=(0.5, -0.3, 0.2)),
    state((-0.3, 0.2, 1.0), vel=(-0.2, 0.4, 0.0), euler=(0, 0, math.radians(30)), rates=(0, 0, -1.0)),
    state((-0.5, 0.0, 0.5), vel=(0.0, 0.0, 0.5)),
]


def flight(c, vp) -> list[tuple[float, ...]]:
    """Every command of the controller over the states, each held for one control period
    (the inner loop, if any, called at every physics step with the state's angles)."""
    ref = WaypointSchedule((GOAL,), 10.0)
    out = []
    for k, s in enumerate(STATES):
        cmd = c.compute(k * CONTROL_DT_S, s, ref)
        if c.inner_loop:
            assert cmd is None, "an inner-loop controller's compute returns None"
            angles = [float(x) for x in (*s.euler, *s.euler_rates)]
            cmds = [c.inner(*angles) for _ in range(SUBSTEPS)]
        else:
            cmds = [cmd]
        for cm in cmds:
            assert isinstance(cm, (Command, RotorThrusts)), type(cm)
            out.append((type(cm).__name__, *(float(x) for x in (cm.controls if isinstance(cm, RotorThrusts) else cm))))
    return out


def limits(vp) -> tuple[tuple[float, float], np.ndarray]:
    """(thrust range [N], largest |τ̃| about body x, y, z [rad/s²]) the rotors can produce at all.

    From the allocation A (rows u, τφ, τθ, τψ per unit control) and each control's range: the
    extreme of a row is Σ max(a_i lo_i, a_i hi_i) (every rotor at whichever end helps), divided
    by the axis' moment of inertia. A command outside these cannot be flown whatever the
    mixer does; commands inside may still be clipped by the mixer's priorities (yaw first).
    """
    A = np.array(vp.allocation, dtype=float)
    lo, hi = np.array(vp.ctrl_range, dtype=float).T
    top = np.maximum(A * lo, A * hi).sum(axis=1)
    bottom = np.minimum(A * lo, A * hi).sum(axis=1)
    reach = np.maximum(top, -bottom)
    ixx, iyy, izz = vp.inertia_kgm2
    return (bottom[0], top[0]), np.array([reach[1] / ixx, reach[2] / iyy, reach[3] / izz])


@pytest.mark.parametrize("name", NAMES)
def test_reset_clears_state(name, vehicle):
    """Fly, reset, fly the same inputs: bit-identical commands (and equal to a fresh instance's)."""
    c = control.make(name)
    c.reset(context(vehicle))
    first = flight(c, vehicle)
    c.reset(context(vehicle))
    second = flight(c, vehicle)
    fresh = control.make(name)
    fresh.reset(context(vehicle))
    assert first == second == flight(fresh, vehicle)


@pytest.mark.parametrize("name", NAMES)
def test_commands_are_finite_and_within_the_vehicle(name, vehicle):
    c = control.make(name)
    c.reset(context(vehicle))
    (u_lo, u_hi), acc_max = limits(vehicle)
    out = flight(c, vehicle)
    assert len({o[0] for o in out}) == 1, "one kind of command per controller"
    cmds = np.array([o[1:] for o in out])
    assert np.isfinite(cmds).all()
    if out[0][0] == "RotorThrusts":  # the actuators' controls themselves: each within its ctrlrange
        lo, hi = np.array(vehicle.ctrl_range, dtype=float).T
        assert ((cmds >= lo) & (cmds <= hi)).all(), cmds
        return
    assert (cmds[:, 0] > 0.0).all() and (cmds[:, 0] >= u_lo).all() and (cmds[:, 0] <= u_hi).all(), cmds[:, 0]
    assert (np.abs(cmds[:, 1:]) <= acc_max).all(), (np.abs(cmds[:, 1:]).max(axis=0), acc_max)


@pytest.mark.parametrize("name", NAMES)
def test_stats_are_json(name, vehicle):
    c = control.make(name)
    c.reset(context(vehicle))
    flight(c, vehicle)
    st = c.stats()
    assert isinstance(st, dict)
    json.loads(json.dumps(st))


@pytest.mark.parametrize("name", NAMES)
def test_parameters_round_trip(name):
    cls = control.get(name)
    _, vals = control.resolve(name)
    assert json.loads(json.dumps(vals)) == vals  # a plain dict
    assert P.values_of(cls, P.split(cls, vals)) == vals
    assert control.resolve(name, vals)[1] == vals
    spec = control.format_spec(name, vals)
    assert control.parse_spec(spec)[0] == name and control.resolve(spec)[1] == vals
    # creating from the resolved values is creating from the defaults: the same dataclasses
    a, b = P.split(cls, vals), P.split(cls, control.resolve(name, {})[1])
    assert [dataclasses.astuple(x) for x in a] == [dataclasses.astuple(x) for x in b]


@pytest.mark.parametrize("name", NAMES)
def test_every_parameter_is_declared_with_unit_bounds_and_doc(name):
    for p in control.parameters(name):
        assert p.unit and p.doc and "\n" not in p.doc, p
        if p.kind in ("float", "int", "tuple"):
            assert p.bounds is not None, f"{name}.{p.name} has no bounds"
            assert p.optional and p.default is None or all(x in p.bounds for x in np.atleast_1d(p.default)), p


@pytest.mark.parametrize("name", NAMES)
def test_unknown_key_and_out_of_bounds_rejected(name):
    with pytest.raises(ConfigError) as e:
        control.make(name, {"no_such_knob": 1.0})
    assert str(e.value).startswith("controller.no_such_knob: unknown parameter") and "\n" not in str(e.value)
    for p in control.parameters(name):
        if p.bounds is None or p.kind == "bool":
            continue
        bad = p.bounds.lo if p.bounds.lo_open else (p.bounds.lo - 1.0 if math.isfinite(p.bounds.lo) else None)
        if bad is None:
            continue
        with pytest.raises(ConfigError, match=rf"^controller\.{p.name}: expected .* in [\[(]"):
            control.make(name, {p.name: [bad] if p.kind == "tuple" else bad})
