"""The checks of a scenario: rates, names, points, trajectories, the formation's targets and
spacing, geometry against the vehicles' hulls and the obstacles, the log's size. Each failure is a
one-line :class:`~mjquad.errors.ConfigError` naming the field and what was expected.

The schema's dataclasses call these functions when they are made, so this module takes them as
plain objects (annotated ``Any``: a :class:`~mjquad.scenario.schema.Scenario`, ``Formation`` or
``VehicleSpec`` by its docstrings) and never imports the schema.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from mjquad.errors import ConfigError
from mjquad.scenario.formation import max_formation_spacing_m, min_formation_spacing_m
from mjquad.scenario.geometry import BoxObstacle, Obstacle, signed_distance_m
from mjquad.scenario.limits import (
    _NAME_RE,
    _RESERVED_NAMES,
    ARENA_HALF_EXTENT_M,
    ARENA_LIMIT_M,
    FORMATION_MARGIN_M,
    MAX_ALTITUDE_M,
    MAX_CONTROL_DT_S,
    MAX_LOG_BYTES,
    MAX_NAME_LENGTH,
    MAX_PHYSICS_DT_S,
    MIN_PHYSICS_DT_S,
    SCENARIO_NAME_RE,
    THESIS_FIGURE_NUMBERS,
    TRAJECTORY_KEYS,
    control_substeps,
    log_size_bytes,
)

__all__ = [
    "check_scenario_name",
    "check_trajectory",
    "validate",
    "check_geometry",
    "check_trajectory_path",
    "check_formation_spacing",
]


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


def _bytes_text(n: float) -> str:
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _check_log_size(s: Any) -> None:
    V = len(s.vehicles)
    wind, noise = s.disturbances.wind_on, s.disturbances.noise_on
    est = log_size_bytes(s.duration_s, s.physics_dt_s, s.control_dt_s, n_vehicles=V, wind=wind, noise=noise)
    if est <= MAX_LOG_BYTES:
        return
    one_tick = log_size_bytes(s.control_dt_s, s.physics_dt_s, s.control_dt_s, n_vehicles=V, wind=wind, noise=noise) - 8 * 7 * V
    k_max = max(0, (MAX_LOG_BYTES - 8 * 7 * V) // one_tick)
    d_max = math.floor(k_max * s.control_dt_s * 1e3) / 1e3  # rounded down: this duration fits
    raise ConfigError(
        "duration_s",
        f"the flight's log would take {_bytes_text(est)} of memory ({V} vehicle{'s' if V != 1 else ''}, "
        f"{s.physics_dt_s:g} s physics step, {s.control_dt_s:g} s control period), more than the bound "
        f"MAX_LOG_BYTES = {_bytes_text(MAX_LOG_BYTES)}; expected duration_s <= {d_max} s "
        f"for these rates and vehicles, got {s.duration_s:g}",
    )


def _check_rates(s: Any) -> None:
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


def _check_formation_targets(s: Any, paths: Mapping[str, Any] | None = None) -> None:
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


def _float_field(field: str, x: Any, unit: str, strict: bool = True) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or (x <= 0 if strict else x < 0):
        kind = "positive" if strict else "non-negative"
        raise ConfigError(field, f"expected a {kind} number of {unit}, got {x!r}")
    return float(x)


def _finite(field: str, x: Any, unit: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ConfigError(field, f"expected a finite number [{unit}], got {x!r}")
    return float(x)


def _check_box(f: str, o: Any) -> None:
    """A box's numbers: a finite centre and yaw, positive half-sizes, every corner over the
    arena's floor (|x|, |y| ≤ :data:`ARENA_HALF_EXTENT_M`), from the floor up (its bottom at
    z ≥ 0: a box below the floor is a typo) to at most :data:`MAX_ALTITUDE_M`.
    """
    _point(f"{f}.center", o.center, 3)
    hs = _point(f"{f}.half_size", o.half_size, 3)
    for k, h in enumerate(hs):
        if h <= 0.0:
            raise ConfigError(f"{f}.half_size", f"expected three positive half-lengths [m], got {list(hs)} ({'xyz'[k]}: {h:g})")
    _finite(f"{f}.yaw_deg", o.yaw_deg, "deg")
    reach = float(abs(o.corners_xy()).max())
    if reach > ARENA_HALF_EXTENT_M:
        raise ConfigError(f, f"the box reaches |x| or |y| = {reach:.4g} m; expected within {ARENA_HALF_EXTENT_M:g} m (the arena's floor)")
    if o.bottom_m < 0.0:
        raise ConfigError(f"{f}.center", f"the box's bottom is at z = {o.bottom_m:.4g} m; expected at least 0 (the floor)")
    if o.top_m > MAX_ALTITUDE_M:
        raise ConfigError(f"{f}.center", f"the box's top is at z = {o.top_m:.4g} m; expected at most {MAX_ALTITUDE_M:g} m")


def _check_gate(f: str, g: Any) -> None:
    """A gate's numbers: its centre within the arena (|x|, |y| ≤ :data:`ARENA_LIMIT_M`, where the
    vehicles may fly), a finite yaw, a positive width and height, the opening above the floor and
    below :data:`MAX_ALTITUDE_M`.
    """
    if not all(hasattr(g, k) for k in ("center", "yaw_deg", "width", "height")):
        raise ConfigError(f, f"expected a Gate, got {type(g).__name__}")
    c = _point(f"{f}.center", g.center, 3)
    if max(abs(c[0]), abs(c[1])) > ARENA_LIMIT_M:
        raise ConfigError(f"{f}.center", f"expected |x|, |y| <= {ARENA_LIMIT_M} m (inside the arena), got {list(c)}")
    _finite(f"{f}.yaw_deg", g.yaw_deg, "deg")
    _positive(f"{f}.width", g.width, "m")
    _positive(f"{f}.height", g.height, "m")
    if c[2] - g.height / 2.0 < 0.0 or c[2] + g.height / 2.0 > MAX_ALTITUDE_M:
        raise ConfigError(f"{f}.center", f"the opening spans z = {c[2] - g.height / 2:.4g} to {c[2] + g.height / 2:.4g} m; "
                                         f"expected within 0 (the floor) to {MAX_ALTITUDE_M:g} m")


def check_trajectory(f: str, v: Any) -> None:
    """Structural checks of ``v.trajectory`` (``f``: the vehicle's field, ``vehicles[i]``): its
    kind and keys, every value's type, sign and unit, the curve inside the arena and below
    :data:`MAX_ALTITUDE_M` (circle and lemniscate: their extent; min-snap: its polynomial, sampled
    by :func:`check_trajectory_path` once the vehicle is known), and how much tilt it asks for.
    A CSV file is read when the references are made (its path may still be relative here).
    """
    tr = v.trajectory
    ft = f"{f}.trajectory"
    if tr.kind not in TRAJECTORY_KEYS:
        raise ConfigError(f"{ft}.kind", f"expected one of {sorted(TRAJECTORY_KEYS)}, got {tr.kind!r}")
    req, opt = TRAJECTORY_KEYS[tr.kind]
    for fld in dataclasses.fields(tr):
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
        _float_field(f"{ft}.speed_mps", tr.speed_mps, "m/s")
        if tr.direction not in ("ccw", "cw"):
            raise ConfigError(f"{ft}.direction", f"expected \"ccw\" or \"cw\", got {tr.direction!r}")
        ph = tr.phase_deg
        if isinstance(ph, bool) or not isinstance(ph, (int, float)) or not math.isfinite(ph):
            raise ConfigError(f"{ft}.phase_deg", f"expected a number of degrees, got {ph!r}")
        half = (r, r)
    else:
        a = _float_field(f"{ft}.size_m", tr.size_m, "metres")
        _float_field(f"{ft}.period_s", tr.period_s, "seconds")
        half = (a, a / 2)
    for axis, (c, h) in enumerate(zip(tr.center_m, half)):
        if abs(c) + h > ARENA_LIMIT_M:
            raise ConfigError(ft, f"the {tr.kind} reaches |{'xy'[axis]}| = {abs(c) + h:g} m; "
                                  f"expected within {ARENA_LIMIT_M} m (inside the arena)")
    # how hard the curve is flown is checked against the vehicle's envelope once its model is
    # compiled (mjquad.simulation.prepare.check_envelope)


def validate(s: Any) -> None:
    """Structural validation of a scenario (everything that needs no vehicle model)."""
    check_scenario_name(s.name)
    _positive("duration_s", s.duration_s, "s")
    _check_rates(s)
    if s.duration_s < s.control_dt_s:
        raise ConfigError("duration_s", f"expected at least one control period ({s.control_dt_s} s), got {s.duration_s}")
    _positive("reach_tolerance_m", s.reach_tolerance_m, "m")
    for k, n in s.thesis_figures:
        if isinstance(n, bool) or not isinstance(n, int) or n not in THESIS_FIGURE_NUMBERS:
            raise ConfigError(f"thesis_figures.{k}", f"expected the number N of a thesis figure 8.N, "
                                                   f"{THESIS_FIGURE_NUMBERS[0]} to {THESIS_FIGURE_NUMBERS[-1]}, got {n!r}")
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
        if isinstance(o, BoxObstacle):
            _check_box(f, o)
            continue
        if not isinstance(o, Obstacle):
            raise ConfigError(f, f"expected an Obstacle (a cylinder) or a BoxObstacle, got {type(o).__name__}")
        _point(f"{f}.center", o.center, 2)
        _positive(f"{f}.radius", o.radius, "m")
        if o.radius > ARENA_LIMIT_M:  # a cylinder wider than the arena is a typo (and its numbers would fill a screen)
            raise ConfigError(f"{f}.radius", f"expected at most {ARENA_LIMIT_M:g} m (the arena's half-width), got {o.radius:.4g} m")
        _positive(f"{f}.height", o.height, "m")
    for i, g in enumerate(s.gates):
        _check_gate(f"gates[{i}]", g)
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


def check_geometry(s: Any, vehicle_radius_m: float, vehicle_half_height_m: float,
                   *,
                   paths: Mapping[str, tuple[Any, Any]] | None = None) -> None:
    """Geometric validation that needs the vehicle's size (read back from the MJCF).

    Rejects a start or waypoint whose vehicle hull would overlap an obstacle or the floor, and
    two vehicles whose hulls would overlap at the start. ``paths`` (vehicle name → (times [s],
    (N, 3) reference positions [m]) at the control ticks, for the vehicles with a trajectory)
    are checked by :func:`check_trajectory_path`.
    """
    for i, v in enumerate(s.vehicles):
        if paths is not None and v.name in paths:
            times, pos = paths[v.name]
            check_trajectory_path(s, i, times, pos=pos, vehicle_radius_m=vehicle_radius_m, vehicle_half_height_m=vehicle_half_height_m)
    for i, v in enumerate(s.vehicles):
        pts = [(f"vehicles[{i}].start", v.start)] + [
            (f"vehicles[{i}].waypoints[{j}]", w) for j, w in enumerate(v.waypoints)
        ]
        for fld, p in pts:
            if p[2] - vehicle_half_height_m <= 0.0:
                raise ConfigError(fld, f"expected z > {vehicle_half_height_m} m (the hull above the floor), got z = {p[2]} m")
            for k, o in enumerate(s.obstacles):
                d = float(signed_distance_m(o, p, grow_h_m=vehicle_radius_m, grow_v_m=vehicle_half_height_m))
                if d < 0.0:
                    raise ConfigError(
                        fld,
                        f"the vehicle (radius {vehicle_radius_m} m, half-height {vehicle_half_height_m} m) at {list(p)} would be "
                        f"inside obstacles[{k}] ({_describe(o)}): {-d:.4g} m into it grown by the hull, expected outside",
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


def check_trajectory_path(s: Any, i: int, times, *, pos, vehicle_radius_m: float,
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
        d = signed_distance_m(o, P, grow_h_m=vehicle_radius_m, grow_v_m=vehicle_half_height_m)
        checks.append((d < 0.0, f"the vehicle (radius {vehicle_radius_m} m) would be inside obstacles[{k}] ({_describe(o)})"))
    for mask, what in checks:
        j = first(mask)
        if j is not None:
            raise ConfigError(ft, f"{what}; the reference at t = {T[j]:.3f} s is at "
                                  f"({P[j, 0]:.3f}, {P[j, 1]:.3f}, {P[j, 2]:.3f}) m")


def _describe(o: Any) -> str:
    """An obstacle in a message: a cylinder's centre and radius, a box's centre, half-sizes and yaw."""
    if isinstance(o, BoxObstacle):
        return f"a box, centre {list(o.center)}, half-sizes {list(o.half_size)} m, yaw {o.yaw_deg:g} deg"
    return f"centre {list(o.center)}, radius {o.radius:.4g} m"


def check_formation_spacing(fm: Any, vehicle_radius_m: float) -> None:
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
