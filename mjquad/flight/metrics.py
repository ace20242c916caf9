"""Closed-loop metrics from a :class:`~mjquad.simulation.log.Log` (pure functions, no simulator).

Per vehicle (``metrics.json`` → ``vehicles.<name>``):

- ``rmse_m``: RMS over the run of the 3-D distance to the active reference [m];
- ``max_error_m``: its maximum [m];
- ``final_error_m``: distance to the last waypoint at the end of the run [m];
- ``waypoints_reached`` / ``waypoints_total``: a waypoint is reached when the vehicle came within
  ``reach_tolerance_m`` of it while it was the active one (checked at every physics step);
- ``goal_time_s``: for waypoints, the first time [s] the vehicle was within ``reach_tolerance_m``
  of its last waypoint while that was the active one (None if never: the time to the goal); for
  a ``min-snap`` trajectory, likewise once the reference's last segment began (the last waypoint
  is its end);
- with ``gates`` in the scenario (a course), for every vehicle with its own reference:
  ``gates_total``, ``gates_passed`` (how many of the gates its path, the centre at every physics
  step, crossed inside the opening along the gate's direction, in order: a gate missed stops the
  count, :func:`mjquad.scenario.geometry.gate_passages`) and ``gate_times_s`` (when, [s]);
- ``max_tilt_deg``: largest angle between body z and world z [deg] over the physics steps;
- ``min_clearance_m``: smallest distance from the collision hull to an obstacle's surface [m]
  over the physics steps (null without obstacles), see :func:`clearance`;
- ``collisions``: contact events between the vehicle and anything else (MuJoCo contacts);
- ``saturation_fraction``: fraction of physics steps in which the mixer saturated;
- ``reference_kind``: ``waypoints`` (the steps), ``formation`` (a follower's virtual point) or
  the trajectory's kind (``min-snap``, ``circle``, ``lemniscate``, ``csv``);
- for a trajectory: ``settling_time_s`` (:data:`TRACKING_SETTLING_S`), ``tracking_rms_m`` and
  ``tracking_max_m``, the RMS and the maximum of the 3-D distance to the reference at the
  control ticks from the settling time on [m] (None when the run ended before it), and
  ``tracking_tolerance_m``, the scenario's ``reach_tolerance_m``. ``waypoints_reached`` /
  ``waypoints_total`` are 0 / 0 (a trajectory has no active waypoint).

:func:`success` judges a run from its ``metrics.json`` (``success``, ``success_reason``).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from mjquad.model.vehicle import VehicleParams
from mjquad.reference.base import WaypointSchedule
from mjquad.reference.trajectories import reference_for
from mjquad.scenario import BoxObstacle, Obstacle, Scenario
from mjquad.scenario.geometry import gate_passages, nearest_distance_m

__all__ = [
    "TRACKING_SETTLING_S",
    "tilt_rad",
    "clearance",
    "vehicle_metrics",
    "tracking_metrics",
    "success",
    "SOLVER_SETTINGS",
    "merge_solver_stats",
    "finite_or_none",
    "percentiles_us",
    "overrun_ticks",
    "FORMATION_SETTLING_S",
    "formation_metrics",
]

#: Time [s] from the start after which a trajectory's tracking error is measured: three
#: closed-loop time constants of the slowest position loop here, the PD's, 1/(ζ_p ω_p) =
#: 1/(0.6 · 1.0 rad/s) ≈ 1.7 s (the MPCs' are shorter), so a start-up transient (a vehicle that
#: does not start on the reference, or the reference's start-up ramp) has decayed to e⁻³ ≈ 5%.
TRACKING_SETTLING_S = 5.0


def tilt_rad(qpos_quat: np.ndarray) -> np.ndarray:
    """Angle between body z and world z [rad] for quaternions (…, 4), w first."""
    qx, qy = qpos_quat[..., 1], qpos_quat[..., 2]
    # R[2,2] = 1 - 2 (qx^2 + qy^2) for a unit quaternion
    return np.arccos(np.clip(1.0 - 2.0 * (qx * qx + qy * qy), -1.0, 1.0))


def clearance(pos: np.ndarray, tilt: np.ndarray, obstacles: Sequence[Obstacle | BoxObstacle], *, p: VehicleParams) -> np.ndarray:
    """Distance from the vehicle's collision hull to the nearest obstacle surface [m], (N,).

    The hull is a cylinder of radius r and half-height h. Tilted by α it reaches at most
    r + h·sin α from its centre horizontally (its rims project to ellipses of semi-axes r and
    r·cos α, shifted by h·sin α) and h·cos α + r·sin α vertically: it lies inside the upright
    cylinder of those reaches about its centre, and the clearance is that cylinder's distance to
    the obstacle, the obstacle grown by the two reaches
    (:func:`mjquad.scenario.geometry.nearest_distance_m`), so it is never overstated. Beside a
    cylinder it is the horizontal gap, above it the vertical gap (beyond its top edge, both: the
    distance to the edge); about a box, its exact distance to the grown box.
    """
    reach = p.radius_m + p.half_height_m * np.sin(tilt)
    reach_v = p.half_height_m * np.cos(tilt) + p.radius_m * np.sin(tilt)
    return nearest_distance_m(obstacles, pos, grow_h_m=reach, grow_v_m=reach_v)


def vehicle_metrics(
    name: str,
    index: int,
    log,
    *,
    scenario: Scenario,
    params: VehicleParams,
    qpos_adr: int,
) -> dict[str, Any]:
    """Metrics of one vehicle (see the module docstring)."""
    spec = scenario.vehicle(name)
    qp = log.qpos[:, qpos_adr : qpos_adr + 7]
    pos_phys = qp[:, 0:3]
    tilt = tilt_rad(qp[:, 3:7])
    err = np.linalg.norm(log.pos[:, index] - log.ref[:, index], axis=1)
    out: dict[str, Any] = {
        "rmse_m": float(np.sqrt(np.mean(err**2))) if len(err) else None,
        "max_error_m": float(err.max()) if len(err) else None,
    }
    fm = scenario.formation
    out["reference_kind"] = "formation" if fm is not None and name in fm.followers else spec.reference_kind
    if spec.trajectory is not None:
        out.update(tracking_metrics(log.t, err, scenario.reach_tolerance_m))
        out["final_error_m"] = float(err[-1]) if len(err) else None
        out["waypoints_reached"] = 0
        out["waypoints_total"] = 0
        if spec.trajectory.kind == "min-snap":  # its end is the last waypoint, the goal from its last segment on
            last_segment_s = float(reference_for(spec).knot_times_s[-2])
            d = np.linalg.norm(pos_phys - np.asarray(spec.waypoints[-1]), axis=1)
            at_goal = np.flatnonzero((d <= scenario.reach_tolerance_m) & (log.t_phys >= last_segment_s))
            out["goal_time_s"] = float(log.t_phys[at_goal[0]]) if at_goal.size else None
    elif spec.waypoints:
        sched = WaypointSchedule(spec.waypoints, spec.dwell_s)
        last = np.asarray(spec.waypoints[-1])
        out["final_error_m"] = float(np.linalg.norm(pos_phys[-1] - last)) if len(pos_phys) else None
        idx = sched.indices(log.t_phys - log.physics_dt_s)  # reference active during step n
        d = np.linalg.norm(pos_phys - sched.waypoints[idx], axis=1)
        within = d <= scenario.reach_tolerance_m
        reached = sorted({int(i) for i in idx[within]})
        at_goal = np.flatnonzero(within & (idx == len(spec.waypoints) - 1))
        out["goal_time_s"] = float(log.t_phys[at_goal[0]]) if at_goal.size else None
        out["waypoints_reached"] = len(reached)
        out["waypoints_total"] = len(spec.waypoints)
    else:
        out["final_error_m"] = float(err[-1]) if len(err) else None
        out["waypoints_reached"] = 0
        out["waypoints_total"] = 0
    if scenario.gates and spec.has_reference:
        times = gate_passages(scenario.gates, log.t_phys, pos_phys)
        out["gates_total"] = len(scenario.gates)
        out["gates_passed"] = len(times)
        out["gate_times_s"] = times
    out["max_tilt_deg"] = float(np.degrees(tilt.max())) if len(tilt) else None
    if scenario.obstacles and len(pos_phys):
        out["min_clearance_m"] = float(clearance(pos_phys, tilt, scenario.obstacles, p=params).min())
    else:
        out["min_clearance_m"] = None
    out["collisions"] = sum(1 for _, v, _ in log.contacts if v == index)
    out["collision_partners"] = sorted({g for _, v, g in log.contacts if v == index})
    out["saturation_fraction"] = float(log.saturated[:, index].mean()) if len(log.saturated) else 0.0
    return out


def tracking_metrics(t: np.ndarray, err: np.ndarray, tolerance_m: float,
                     *,
                     settling_s: float = TRACKING_SETTLING_S) -> dict[str, Any]:
    """Tracking error of a trajectory from ``settling_s`` on: the times ``t`` [s] and distances
    to the reference ``err`` [m] of the control ticks → ``settling_time_s``, ``tracking_rms_m``,
    ``tracking_max_m`` (None without a tick after the settling time), ``tracking_tolerance_m``.
    """
    e = np.asarray(err)[np.asarray(t) >= settling_s]
    return {
        "settling_time_s": settling_s,
        "tracking_rms_m": float(np.sqrt(np.mean(e**2))) if e.size else None,
        "tracking_max_m": float(e.max()) if e.size else None,
        "tracking_tolerance_m": tolerance_m,
    }


def success(m: Mapping[str, Any], scheduled: Mapping[str, int] | None = None) -> tuple[bool, str]:
    """Whether a run succeeded, and why not, from its ``metrics.json`` (a dict): the run
    completed, no vehicle collided, and each vehicle met its reference's goal (by reference kind, below).

    - ``waypoints`` (steps): every waypoint reached (within ``reach_tolerance_m`` while it was
      the active one); with ``scheduled`` (vehicle → how many of its waypoints had their turn
      within the flight, for a flight cut short of its schedule) only those;
    - a trajectory (``min-snap``, ``circle``, ``lemniscate``, ``csv``): the RMS of the tracking
      error over the control ticks after the settling time (``tracking_rms_m``) is within
      ``tracking_tolerance_m`` (the scenario's ``reach_tolerance_m``, the same distance that
      counts a waypoint as reached). The RMS, not the maximum: in gusty wind one gust's excursion
      is not a reference left unfollowed, while a controller that saturates and lags has a large
      error all along; a run that ended before the settling time has no such ticks and fails;
    - ``formation`` (a follower): none of its own (the formation's errors are reported apart).

    A vehicle on a course (``gates_total`` > 0, the scenario's ``gates``) is judged by the course
    instead of its reference's kind: every gate passed in order (``gates_passed``) and the goal
    reached (``goal_time_s`` not None: its last waypoint, within ``reach_tolerance_m``). Its
    reference is a guide through the gates, and how closely a planner follows it is reported
    (``tracking_rms_m``), not judged: a course is flown when its gates are.

    Older metrics files without ``reference_kind`` are read as waypoints. The reason is "" on
    success, else the failures joined by "; " (e.g. ``uav1: waypoints 3/5``).
    """
    status = m.get("exit_status")
    if status != "completed":
        return False, f"exit status {status}"
    out = []
    for name, vm in (m.get("vehicles") or {}).items():
        kind = vm.get("reference_kind", "waypoints")
        gates = vm.get("gates_total") or 0
        if gates:
            if (vm.get("gates_passed") or 0) < gates:
                out.append(f"{name}: gates {vm.get('gates_passed') or 0}/{gates} passed in order")
            if vm.get("goal_time_s") is None:
                out.append(f"{name}: goal not reached")
        elif kind in ("waypoints", "formation"):
            total = vm.get("waypoints_total") or 0
            need = min(total, scheduled[name]) if scheduled is not None and name in scheduled else total
            if (vm.get("waypoints_reached") or 0) < need:
                cut = f" scheduled within the flight, of {total}" if need != total else ""
                out.append(f"{name}: waypoints {vm.get('waypoints_reached')}/{need}{cut}")
        else:
            rms, tol = vm.get("tracking_rms_m"), vm.get("tracking_tolerance_m")
            if rms is None or tol is None:
                out.append(f"{name}: no tracking error after the settling time ({vm.get('settling_time_s')} s)")
            elif rms > tol:
                out.append(f"{name}: {kind} tracking error {rms:.3f} m rms > {tol:g} m after {vm.get('settling_time_s')} s")
        if (vm.get("collisions") or 0) > 0:
            out.append(f"{name}: {vm['collisions']} collision(s) with {', '.join(vm.get('collision_partners') or [])}")
    return not out, "; ".join(out)


#: Keys of a controller's ``stats()`` that are its settings, not counters: the run-level block
#: keeps them as they are (the first vehicle's) instead of adding them up.
SOLVER_SETTINGS = frozenset({"horizons"})


def merge_solver_stats(blocks: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The run-level ``solver`` block from the vehicles' blocks (each vehicle keeps its own in
    ``vehicles.<name>.solver``): counters add up over vehicles, also inside nested count tables
    (``qp_status_counts``, ``input_sources``); ``*_max`` / ``max_*`` take the maximum; lists of
    events are concatenated; settings (:data:`SOLVER_SETTINGS`) and text keep the first value.
    """
    out: dict[str, Any] = {}
    for b in blocks:
        for k, val in b.items():
            if k not in out:
                out[k] = merge_solver_stats([val]) if isinstance(val, Mapping) and k not in SOLVER_SETTINGS else (
                    list(val) if isinstance(val, list) else val)
                continue
            cur = out[k]
            if k in SOLVER_SETTINGS:
                continue
            if isinstance(val, Mapping) and isinstance(cur, dict):
                out[k] = merge_solver_stats([cur, val])
            elif isinstance(val, list) and isinstance(cur, list):
                cur.extend(val)
            elif isinstance(val, (int, float)) and not isinstance(val, bool) and isinstance(cur, (int, float)) and not isinstance(cur, bool):
                out[k] = max(cur, val) if (k.endswith("_max") or k.startswith("max_")) else cur + val
    return out


def finite_or_none(x: Any) -> Any:
    """Replace non-finite floats by None, recursively (JSON has no NaN or Infinity)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_none(v) for v in x]
    return x


def percentiles_us(samples_s: np.ndarray) -> dict[str, float | None]:
    """Median, p95 and max of wall-time samples [s], in microseconds."""
    s = np.asarray(samples_s, dtype=float).ravel()
    if s.size == 0:
        return {"median_us": None, "p95_us": None, "max_us": None}
    return {
        "median_us": float(np.median(s) * 1e6),
        "p95_us": float(np.percentile(s, 95) * 1e6),
        "max_us": float(s.max() * 1e6),
    }


def overrun_ticks(samples_s: np.ndarray, period_s: float) -> int:
    """How many compute-time samples [s] exceed the control period ``period_s`` [s]: ticks whose
    controller would not have kept up in real time.
    """
    return int(np.count_nonzero(np.asarray(samples_s, dtype=float) > period_s))


#: Formation errors are measured after this settling time [s]: the followers start on their
#: virtual points, and the first 2 s cover the start-up transient of the leader's first move
#: (about one closed-loop time constant 1/(ζ ω_p) of the position loops).
FORMATION_SETTLING_S = 2.0


def formation_metrics(log, scenario: Scenario, world) -> dict[str, Any]:
    """``formation`` block: each follower's error from its virtual point after the settling
    time (RMS and max, 3-D [m]), and the smallest centre-to-centre distance between any two
    vehicles over the physics steps [m] (with the hull diameter for comparison).
    """
    fm = scenario.formation
    names = list(log.vehicle_names)
    mask = log.t >= FORMATION_SETTLING_S
    out: dict[str, Any] = {"settling_time_s": FORMATION_SETTLING_S, "spacing_m": fm.spacing_m, "followers": {}}
    for f in fm.followers:
        i = names.index(f)
        e = np.linalg.norm(log.pos[mask, i] - log.ref[mask, i], axis=1)
        out["followers"][f] = {
            "target": fm.target_of(f),
            "rms_error_m": float(np.sqrt(np.mean(e**2))) if e.size else None,
            "max_error_m": float(e.max()) if e.size else None,
        }
    sep = np.inf
    adr = [h.qpos_adr for h in world.handles]
    for a in range(len(adr)):
        for b in range(a + 1, len(adr)):
            d = np.linalg.norm(log.qpos[:, adr[a] : adr[a] + 3] - log.qpos[:, adr[b] : adr[b] + 3], axis=1)
            if d.size:
                sep = min(sep, float(d.min()))
    out["min_separation_m"] = sep if math.isfinite(sep) else None
    out["hull_diameter_m"] = 2.0 * max(p.radius_m for p in world.vehicles)  # the largest hull (vehicles may differ)
    fe = [v["rms_error_m"] for v in out["followers"].values() if v["rms_error_m"] is not None]
    out["rms_error_m"] = float(np.sqrt(np.mean(np.square(fe)))) if fe else None
    mx = [v["max_error_m"] for v in out["followers"].values() if v["max_error_m"] is not None]
    out["max_error_m"] = max(mx) if mx else None
    return out
