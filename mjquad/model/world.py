"""Compose the scene (arena + N vehicles + obstacles) with dm_control.mjcf and compile it.

Only this module imports dm_control. Each vehicle is a freshly parsed copy of
``assets/quadrotor.xml`` whose model name is the vehicle name, so every element is prefixed
(``uav1/thrust1``); it is attached to the arena and given a free joint on the attachment frame.
Obstacles are geoms in the world body, named ``obstacle0``, ``obstacle1``... in the scenario's
order: a vertical cylinder standing on the floor, or a box turned by its yaw (a quaternion, w
first), both with the same contact settings (contype = conaffinity = 1, the vehicles' hulls').
After compiling, each vehicle's physical parameters are read back from the compiled model
(:class:`VehicleParams`), so the MJCF is the single source of truth.
"""

from __future__ import annotations

import dataclasses
import os
import weakref
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np


def _import_mjcf():
    """Import dm_control.mjcf without letting dm_control start a GL backend of its own.

    dm_control reads MUJOCO_GL at import and initialises its renderer (GLFW warns without a
    display; an unusable EGL raises). mjquad renders with mujoco.Renderer only, so dm_control's
    renderer is disabled while it is imported; the user's MUJOCO_GL is restored for mujoco.
    """
    old = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = "disable"
    try:
        from dm_control import mjcf as _mjcf
    finally:
        if old is None:
            os.environ.pop("MUJOCO_GL", None)
        else:
            os.environ["MUJOCO_GL"] = old
    return _mjcf


mjcf = _import_mjcf()

from mjquad.errors import ConfigError, describe, one_line
from mjquad.model.vehicle import GRAVITY_MPS2, VehicleHandles, VehicleParams, read_vehicle  # noqa: F401  (re-exported)
from mjquad.scenario import DEFAULT_PHYSICS_DT_S, BoxObstacle, Obstacle, Scenario
from mjquad.scenario.geometry import yaw_quat
from mjquad.scenario.vehicles import ASSETS_DIR, BUILTIN, DEFAULT_VEHICLE, check_vehicle_files, is_builtin_path, resolve_path

__all__ = [
    "VEHICLE_XML",
    "ARENA_XML",
    "CHASE_DISTANCE_RADII",
    "MJCF_ERROR_CHARS",
    "World",
    "make_vehicle",
    "build_world",
    "build_scenario_world",
    "describe_builtin_vehicles",
]

VEHICLE_XML = BUILTIN[DEFAULT_VEHICLE].path
ARENA_XML = ASSETS_DIR / "arena.xml"
#: Chase camera of a vehicle that has none: behind and above it, this many hull radii away
#: (the ardrone's own chase camera sits 2.2 m behind its 0.26 m hull: about 8.5 radii).
CHASE_DISTANCE_RADII = 8.5
#: An MJCF parser's or compiler's message quoted in an error is cut to this many characters.
MJCF_ERROR_CHARS = 200
#: Elements of a vehicle file that belong to the scene, not the vehicle (removed, and reported).
_SCENE_ELEMENTS = ("option", "size", "visual", "statistic")
#: chase cameras added by make_vehicle whose position is still in hull radii (mjcf elements take
#: no attributes of ours, so they are remembered here until build_world scales them)
_UNSCALED_CHASE: "weakref.WeakSet" = weakref.WeakSet()


@dataclasses.dataclass
class World:
    """A compiled scene: the mjcf root (for export), the MuJoCo model and per-vehicle data."""

    root: mjcf.RootElement
    model: mujoco.MjModel
    vehicles: tuple[VehicleParams, ...]
    handles: tuple[VehicleHandles, ...]
    obstacles: tuple[Obstacle | BoxObstacle, ...]
    obstacle_geom_ids: tuple[int, ...]
    #: per vehicle: what the composition changed in its file (see mjquad.scenario.vehicles); empty for built-ins
    notes: tuple[tuple[str, ...], ...] = ()

    def params(self, name: str) -> VehicleParams:
        for p in self.vehicles:
            if p.name == name:
                return p
        raise KeyError(name)

    def initial_qpos(self, starts: Sequence[Sequence[float]]) -> np.ndarray:
        """qpos with each vehicle level at its start position (identity quaternion)."""
        q = self.model.qpos0.copy()
        for h, s in zip(self.handles, starts):
            q[h.qpos_adr : h.qpos_adr + 7] = (*s, 1.0, 0.0, 0.0, 0.0)
        return q

    def to_xml(self) -> str:
        return self.root.to_xml_string()


def make_vehicle(name: str, path: Path | str = VEHICLE_XML, field: str = "vehicle") -> tuple[mjcf.RootElement, list[str], str | None]:
    """A fresh copy of a vehicle MJCF with model name ``name`` (never attach one twice), made
    ready to attach by the rules of :mod:`mjquad.scenario.vehicles`.

    Returns the root, the notes (what was removed or added, one line each) and the file's angle
    unit (None for a built-in vehicle, which uses no angle-valued attribute).
    """
    path = Path(path)
    builtin = is_builtin_path(path)
    if not builtin:  # each file it uses a regular file within the limits, before the parser opens any
        check_vehicle_files(path, field)
    try:
        v = mjcf.from_path(str(path))
    except Exception as e:  # lxml's XMLSyntaxError, dm_control's ValueError/KeyError on a non-MJCF file
        raise ConfigError(field, f"{path}: not a usable MJCF file ({describe(e, MJCF_ERROR_CHARS)})") from None
    notes: list[str] = []
    v.model = name
    tops = list(v.worldbody.body)
    if len(tops) != 1:
        raise ConfigError(field, f"{path}: expected one top-level body (the vehicle), found {len(tops)}")
    loose = list(v.worldbody.geom)
    if loose:
        raise ConfigError(field, f"{path}: {len(loose)} geom(s) outside the vehicle's body (a floor?); expected the vehicle alone")
    body = tops[0]
    for attr in ("pos", "quat", "euler", "axisangle", "xyaxes", "zaxis"):
        if getattr(body, attr, None) is not None:
            setattr(body, attr, None)
            notes.append(f"body {body.name or '(unnamed)'}: its {attr} in the file is not used (the vehicle starts level at its start)")
    free = [j for j in v.find_all("joint") if getattr(j, "tag", "") == "freejoint" or getattr(j, "type", None) == "free"]
    for j in free:
        if j.parent is not body:
            raise ConfigError(field, f"{path}: free joint {j.name or '(unnamed)'} is not on the top-level body")
        j.remove()
        notes.append(f"free joint {j.name or '(unnamed)'} of the file replaced by the scene's (on the attachment frame)")
    for tag in _SCENE_ELEMENTS:
        el = getattr(v, tag)
        removed = _clear(el)
        if removed:
            notes.append(f"<{tag}> of the file not used ({', '.join(removed)}): the arena and the scenario own it")
    keys = list(v.keyframe.key) if v.keyframe is not None else []
    for k in keys:
        k.remove()
    if keys:
        notes.append(f"{len(keys)} <keyframe> key(s) of the file not used: each run starts in hover at its start")
    angle = None
    if not builtin:
        angle = v.compiler.angle or "degree"
    v.compiler.angle = None
    if v.find("camera", "chase") is None:
        notes.append("no camera 'chase': one added behind the vehicle")
        cam = body.add("camera", name="chase", mode="trackcom", pos=[-CHASE_DISTANCE_RADII, 0.0, 0.45 * CHASE_DISTANCE_RADII],
                       xyaxes=[0, -1, 0, 0.4, 0, 1], fovy=60)
        _UNSCALED_CHASE.add(cam)  # in hull radii: scaled once the radius is known (build_world)
    return v, ([] if builtin else notes), angle


def _clear(el) -> list[str]:
    """Remove every attribute and child of a scene-level element; their names, for the notes."""
    if el is None:
        return []
    removed = [f"{k}={val!r}" if not isinstance(val, (list, tuple)) else f"{k}={list(val)}" for k, val in el.get_attributes().items()]
    for k in list(el.get_attributes()):
        setattr(el, k, None)
    for child in list(el.all_children()):
        sub = _clear(child)
        removed += [f"{child.tag}.{r}" for r in sub]
    return removed


def build_world(
    vehicle_names: Sequence[str],
    starts: Sequence[Sequence[float]],
    obstacles: Sequence[Obstacle | BoxObstacle] = (),
    *,
    physics_dt_s: float = DEFAULT_PHYSICS_DT_S,
    render_size: tuple[int, int] = (640, 480),
    rotor_time_constant_s: float = 0.0,
    mass_scale: float = 1.0,
    inertia_scale: float = 1.0,
    vehicle_files: Sequence[Path | str] | None = None,
    vehicle_labels: Sequence[str] | None = None,
) -> World:
    """Compose and compile the arena with the given vehicles and obstacles.

    Args:
        vehicle_names: unique identifiers; each prefixes its vehicle's elements.
        starts: (x, y, z) [m] of each vehicle at t = 0 (also the attachment frame's pos).
        obstacles: vertical cylinders standing on the floor and oriented boxes.
        physics_dt_s: MuJoCo timestep [s] (overrides the arena's).
        render_size: (width, height) [px] of the largest off-screen render; the off-screen
            framebuffer is enlarged to it.
        rotor_time_constant_s: > 0 makes each motor a first-order lag of this time constant
            [s] (MuJoCo ``dyntype="filter"``); 0 keeps thrust instantaneous (motor dynamics neglected).
        mass_scale: plant/model mismatch: factor [1] on the compiled model's mass, applied
            *after* the parameters are read back, so the returned VehicleParams (what
            controllers use) stay nominal.
        inertia_scale: plant/model mismatch: factor [1] on the compiled model's inertia, applied
            likewise after the parameters are read back.
        vehicle_files: each vehicle's MJCF file (default: the built-in ``ardrone``).
        vehicle_labels: what each vehicle is called in its parameters and errors (its built-in
            name or the file as the scenario gave it).
    """
    if len(set(vehicle_names)) != len(vehicle_names):
        raise ValueError(f"vehicle names must be unique, got {list(vehicle_names)}")
    files = [Path(f) for f in vehicle_files] if vehicle_files is not None else [VEHICLE_XML] * len(vehicle_names)
    labels = list(vehicle_labels) if vehicle_labels is not None else [DEFAULT_VEHICLE if f == VEHICLE_XML else str(f) for f in files]
    arena = mjcf.from_path(str(ARENA_XML))
    arena.option.timestep = physics_dt_s
    glob = getattr(arena.visual, "global")
    glob.offwidth = max(int(glob.offwidth or 640), int(render_size[0]))
    glob.offheight = max(int(glob.offheight or 480), int(render_size[1]))
    frames, notes, angles = [], [], {}
    for i, (name, start, f) in enumerate(zip(vehicle_names, starts, files)):
        field = f"vehicles[{i}].vehicle"
        v, vnotes, angle = make_vehicle(name, f, field)
        if angle is not None:
            angles.setdefault(angle, field)
        if rotor_time_constant_s > 0.0:
            _add_rotor_lag(v, rotor_time_constant_s)
        try:
            frame = arena.attach(v)
        except Exception as e:  # dm_control: conflicting <compiler> attributes, name clashes
            raise ConfigError(field, f"{f}: cannot be composed into the scene ({describe(e, MJCF_ERROR_CHARS)})") from None
        frame.pos = [float(c) for c in start]
        frame.add("freejoint")  # MuJoCo names it "<vehicle>/"
        frames.append((name, v, frame))
        notes.append(tuple(vnotes))
    if len(angles) > 1:
        raise ConfigError(list(angles.values())[1], f"vehicle files use different angle units ({', '.join(angles)}); one scene has one")
    if angles:
        arena.compiler.angle = next(iter(angles))
    for i, o in enumerate(obstacles):
        if o.shape == "box":  # turned by a quaternion, not an angle: the scene's angle unit is the vehicles'
            shape = dict(type="box", size=list(o.half_size), pos=list(o.center), quat=list(yaw_quat(o.yaw_rad)))
        else:
            shape = dict(type="cylinder", size=[o.radius, o.height / 2.0], pos=[o.center[0], o.center[1], o.height / 2.0])
        arena.worldbody.add("geom", name=f"obstacle{i}", **shape, material="obstacle", contype=1, conaffinity=1)
    model = _compile(arena, files)
    g = float(-model.opt.gravity[2])
    if abs(g - GRAVITY_MPS2) > 1e-12 or model.opt.gravity[0] or model.opt.gravity[1]:
        raise ValueError(f"arena gravity must be (0, 0, -{GRAVITY_MPS2}), got {model.opt.gravity}")
    params, handles = _read_all(model, frames, labels)
    rescaled = False
    for (_name, v, _frame), p in zip(frames, params):
        cam = v.find("camera", "chase")
        if cam in _UNSCALED_CHASE:
            cam.pos = [c * p.radius_m for c in cam.pos]
            _UNSCALED_CHASE.discard(cam)
            rescaled = True
    if rescaled:
        model = _compile(arena, files)
        params, handles = _read_all(model, frames, labels)
    if mass_scale != 1.0 or inertia_scale != 1.0:
        for h in handles:
            model.body_mass[h.core_body_id] *= mass_scale
            model.body_inertia[h.core_body_id] *= inertia_scale
        mujoco.mj_setConst(model, mujoco.MjData(model))
    obst_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{i}") for i in range(len(obstacles)))
    return World(arena, model, tuple(params), tuple(handles), tuple(obstacles), obst_ids, tuple(notes))


def _compile(arena: mjcf.RootElement, files: Sequence[Path]) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    except ValueError as e:  # MuJoCo's compiler error on a user's vehicle
        user = [str(f) for f in files if not is_builtin_path(f)]
        if not user:
            raise
        raise ConfigError("vehicle", f"{', '.join(user)}: MuJoCo cannot compile the scene ({one_line(str(e), MJCF_ERROR_CHARS)})") from None


def _read_all(model: mujoco.MjModel, frames, labels) -> tuple[list[VehicleParams], list[VehicleHandles]]:
    params, handles = [], []
    for i, ((name, _v, _frame), label) in enumerate(zip(frames, labels)):
        frame_id = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{name}/")
        p, h = read_vehicle(model, name, frame_id, field=f"vehicles[{i}].vehicle", vehicle=label)
        params.append(p)
        handles.append(h)
    return params, handles


def _add_rotor_lag(v: mjcf.RootElement, tau_s: float) -> None:
    """Replace each rotor ``motor`` by the same actuator with first-order dynamics.

    A MuJoCo motor is a ``general`` actuator with unit gain and no bias; ``dyntype="filter"``
    adds act' = (ctrl - act)/tau and the force becomes gain * act. Order, names, sites, gears
    and ranges are kept, so the read-back and the mixer see the same vehicle.
    """
    rotor_default = v.find("default", "rotor")
    default_range = rotor_default.motor.ctrlrange if rotor_default is not None and rotor_default.motor is not None else None
    motors = list(v.find_all("actuator"))
    specs = []
    for a in motors:
        rng = a.ctrlrange if a.ctrlrange is not None else default_range
        if rng is None or a.site is None:
            raise ConfigError("disturbances.rotor_time_constant_s",
                              f"{v.model}: rotor lag needs site actuators with an explicit ctrlrange ({a.name})")
        specs.append(dict(name=a.name, site=a.site, gear=list(a.gear if a.gear is not None else [0, 0, 1, 0, 0, 0]), ctrlrange=list(rng)))
        a.remove()
    for sp in specs:
        v.actuator.add(
            "general",
            name=sp["name"],
            site=sp["site"],
            gear=sp["gear"],
            ctrlrange=sp["ctrlrange"],
            ctrllimited="true",
            dyntype="filter",
            dynprm=[tau_s],
            gainprm=[1.0],
            biasprm=[0.0, 0.0, 0.0],
        )


def build_scenario_world(s: Scenario, render_size: tuple[int, int] = (640, 480)) -> World:
    """:func:`build_world` for a scenario's vehicles, starts and obstacles."""
    d = s.disturbances
    return build_world(
        [v.name for v in s.vehicles],
        [v.start for v in s.vehicles],
        s.obstacles,
        physics_dt_s=s.physics_dt_s,
        render_size=render_size,
        rotor_time_constant_s=d.rotor_time_constant_s,
        mass_scale=d.mass_scale,
        inertia_scale=d.inertia_scale,
        vehicle_files=[resolve_path(v.vehicle, f"vehicles[{i}].vehicle") for i, v in enumerate(s.vehicles)],
        vehicle_labels=[v.vehicle for v in s.vehicles],
    )


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise ValueError(f"compiled model has no {obj.name[6:].lower()} named {name!r}")
    return i


def describe_builtin_vehicles() -> list[tuple[str, VehicleParams, str]]:
    """(name, parameters, description) of every built-in vehicle, each read from its own model."""
    out = []
    for name, b in BUILTIN.items():
        w = build_world(["v"], [(0.0, 0.0, 1.0)], vehicle_files=[b.path], vehicle_labels=[name])
        out.append((name, w.vehicles[0], b.what))
    return out
