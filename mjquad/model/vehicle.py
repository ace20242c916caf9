"""A vehicle as the compiled model defines it: mass, inertia, centre of mass, actuators.

Nothing here is assumed about the vehicle's file beyond its being a free-flying rigid body
(possibly several bodies welded together) with force actuators acting on it. After the scene is
compiled, :func:`read_vehicle` reads, for the subtree of the vehicle's free body:

- the mass, the centre of mass (COM) in the free body's frame, and the full inertia tensor
  about the COM in body axes (composite of every body of the subtree);
- every actuator acting on the vehicle, as a column of the **allocation matrix** ``A`` (4 × m):
  ``(u, τφ, τθ, τψ) = A @ ctrl``, u the thrust along body z [N], τ the torques about body x, y, z
  through the COM [N m]. Two kinds are understood: a *site* transmission on a site of the vehicle
  (a rotor: gear (0 0 1 0 0 ±c), or a whole wrench on one site, as Menagerie's Crazyflie has:
  one collective-thrust and three moment actuators) and nothing else; the column is the site's
  gear turned into body axes, times the actuator's fixed gain, with the moment of the force about
  the COM added;
- the limits of each actuator's control from ``ctrlrange`` (a thrust actuator must be limited);
- the collision hull: the radius [m] of the smallest vertical cylinder about the COM that holds
  every colliding geom of the vehicle, and its half-height.

Vehicles that cannot be flown this way are a :class:`~mjquad.errors.ConfigError` that says why:
an allocation of rank < 4 (which two axes cannot be separated, with the rotors' yaw signs), lateral
thrust (tilted rotors), hover thrust beyond the actuators or too little thrust to manoeuvre
(:data:`MIN_THRUST_TO_WEIGHT`), an actuator that is not a plain force actuator.

This module imports mujoco and numpy only (no dm_control).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import mujoco
import numpy as np

from mjquad.errors import ConfigError

__all__ = [
    "GRAVITY_MPS2",
    "MIN_THRUST_TO_WEIGHT",
    "REL_TOL",
    "MAX_ACTUATOR_GAIN",
    "AXES",
    "THESIS_ROWS",
    "VehicleParams",
    "VehicleHandles",
    "subtree",
    "mass_properties",
    "max_collective_thrust",
    "hover_controls",
    "read_vehicle",
]

#: Standard gravity [m/s^2]; the arena's <option gravity> must agree (checked at build).
GRAVITY_MPS2 = 9.81
#: Smallest thrust-to-weight ratio accepted: the largest total thrust with zero torque over m g.
#: At 1.3 the vehicle keeps 0.3 g (2.9 m/s²) of vertical acceleration at hover, or can hold
#: altitude at a tilt of acos(1/1.3) = 40°: the controllers' tilt limits (≈ 6–10°) and altitude
#: loops (≈ 2 rad/s) need far less, so a vehicle below it cannot manoeuvre as a quadrotor must.
MIN_THRUST_TO_WEIGHT = 1.3
#: Relative tolerance for "no lateral force" (thrust along body z) and for layout comparisons.
REL_TOL = 1e-9
#: Largest |gear × gain| of an actuator [N, or N m, per unit of control]: the strongest rotor of a
#: drone is some hundred newtons per unit; 1e6 keeps any real vehicle (and any choice of control
#: units) and refuses an overflow (1e300 made the allocation's rank meaningless) or a typo.
MAX_ACTUATOR_GAIN = 1e6
#: Row order of the allocation matrix (Command's: the thrust, then the torques about body x, y,
#: z), and a readable name for each.
AXES = ("u", "tau_phi", "tau_theta", "tau_psi")
#: The rows (u, τψ, τθ, τφ) of the thesis' wrench order taken from :data:`AXES`' order, and back
#: (the permutation is its own inverse). The allocation's solvers (the closed forms and linear
#: programs here, the general mixer) compute in the thesis' order, as they always have, so their
#: results are unchanged to the bit; the log's ``command`` keeps that order (mjquad.simulation.log).
THESIS_ROWS = (0, 3, 2, 1)
_TRN_NAMES = {0: "joint", 1: "joint-in-parent", 2: "slider-crank", 3: "tendon", 5: "body"}
_AXIS_TEXT = {"u": "thrust", "tau_psi": "yaw", "tau_theta": "pitch", "tau_phi": "roll"}


@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of one vehicle, read back from the compiled model.

    Attributes:
        name: vehicle name (MJCF prefix).
        mass_kg: total mass [kg].
        inertia_kgm2: diagonal (Ixx, Iyy, Izz) of the inertia tensor about the COM [kg m^2],
            body axes (the principal moments when the tensor is diagonal).
        arm_m: mean distance of the rotors from the COM in body x-y [m] (0 for a wrench vehicle).
        yaw_coeff_m: c, mean yaw reaction torque per newton of rotor thrust [m] (0 for a wrench vehicle).
        f_max_n: largest control of one thrust actuator [N].
        radius_m: radius of the collision hull about the COM [m].
        half_height_m: half-height of the collision hull [m].
        gravity_mps2: magnitude of gravity [m/s^2].
        inertia_tensor_kgm2: the full 3 × 3 tensor about the COM, body axes [kg m^2], row-major.
        com_m: the COM in the free body's frame [m].
        allocation: A (4 × m), rows (u [N], τφ, τθ, τψ [N m]) per unit of each actuator's control.
        ctrl_range: (low, high) of each actuator's control, in the columns' order.
        layout: "+", "x", "wrench" or "other" (what :func:`read_vehicle` recognised).
        vehicle: the built-in vehicle's name or the file it came from.
    """

    name: str
    mass_kg: float
    inertia_kgm2: tuple[float, float, float]
    arm_m: float
    yaw_coeff_m: float
    f_max_n: float
    radius_m: float
    half_height_m: float
    gravity_mps2: float = GRAVITY_MPS2
    inertia_tensor_kgm2: tuple[float, ...] | None = None
    com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    allocation: tuple[tuple[float, ...], ...] | None = None
    ctrl_range: tuple[tuple[float, float], ...] | None = None
    layout: str = "+"
    vehicle: str = "ardrone"
    #: largest total thrust with zero torque [N] (:func:`max_collective_thrust`); None: 4 f_max
    max_thrust_n: float | None = None

    @property
    def hover_thrust_n(self) -> float:
        """Total thrust that balances the weight, m*g [N]."""
        return self.mass_kg * self.gravity_mps2

    @property
    def inertia_is_diagonal(self) -> bool:
        t = self.inertia_tensor_kgm2
        return t is None or (t[1] == 0.0 and t[2] == 0.0 and t[3] == 0.0 and t[5] == 0.0 and t[6] == 0.0 and t[7] == 0.0)

    @property
    def inertia_for_plant(self) -> tuple[float, ...]:
        """What :func:`mjquad.dynamics.plant.body_torques` takes: the diagonal, or the full tensor (9)."""
        return self.inertia_kgm2 if self.inertia_is_diagonal else tuple(self.inertia_tensor_kgm2)

    @property
    def thrust_to_weight(self) -> float:
        """Largest total thrust with zero torque over the weight [-]."""
        return (self.max_thrust_n if self.max_thrust_n is not None else 4.0 * self.f_max_n) / self.hover_thrust_n


@dataclasses.dataclass(frozen=True)
class VehicleHandles:
    """Indices into the compiled model for one vehicle (resolved once, after compiling)."""

    name: str
    qpos_adr: int  # start of (x, y, z, qw, qx, qy, qz) in qpos
    qvel_adr: int  # start of (v, omega_body) in qvel
    ctrl_adr: tuple[int, ...]  # actuator ids, in the allocation's column order
    frame_body_id: int  # the free body
    core_body_id: int  # the body carrying the mass (the free body's heaviest child, or itself)
    geom_ids: tuple[int, ...]  # every geom of the vehicle
    collision_geom_id: int  # its largest colliding geom


def subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """Ids of ``root`` and every body below it."""
    out = [root]
    for b in range(root + 1, model.nbody):
        p = int(model.body_parentid[b])
        if p in out:
            out.append(b)
    return out


def _frame_kinematics(model: mujoco.MjModel, frame: int, qpos_adr: int) -> mujoco.MjData:
    """MjData with the vehicle's free body at the origin, level: world axes = body axes."""
    d = mujoco.MjData(model)
    d.qpos[qpos_adr : qpos_adr + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    mujoco.mj_kinematics(model, d)
    return d


def mass_properties(model: mujoco.MjModel, bodies: Sequence[int], d: mujoco.MjData) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], COM [m], inertia tensor about the COM [kg m^2]) of ``bodies`` in the free
    body's axes (``d`` from :func:`_frame_kinematics`): Σ R_b I_b R_bᵀ + m_b (|r|² E − r rᵀ).
    """
    m = np.array([model.body_mass[b] for b in bodies])
    mass = float(m.sum())
    if mass <= 0.0:
        raise ValueError("no mass")
    pos = np.array([d.xipos[b] for b in bodies])
    com = (m[:, None] * pos).sum(axis=0) / mass
    inertia = np.zeros((3, 3))
    for b, mb, pb in zip(bodies, m, pos):
        R = d.ximat[b].reshape(3, 3)
        r = pb - com
        inertia += R @ np.diag(model.body_inertia[b]) @ R.T + mb * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


#: Primal feasibility tolerance of the closed forms below, that of scipy's HiGHS (its default),
#: so a control at its limit within rounding counts as within it, as the LP would count it.
FEASIBILITY_TOL = 1e-7


def _square(A: np.ndarray) -> bool:
    """Four actuators and rank 4: the wrench fixes the controls (the LPs below have closed forms)."""
    return A.shape == (4, 4) and np.linalg.matrix_rank(A) == 4


def max_collective_thrust(A: np.ndarray, rng: np.ndarray) -> float:
    """Largest u with τ = 0 reachable within the limits: a small LP (scipy's HiGHS); with four
    actuators its closed form (zero torque is the line of controls t·A⁻¹e₁, u = t, so u is the
    largest t that keeps every control within its range), which spares ``mjquad list`` and the
    model's read-back scipy's import.
    """
    A = np.asarray(A, dtype=float)[list(THESIS_ROWS)]  # (the torque rows' order changes no value: see THESIS_ROWS)
    rng = np.asarray(rng, dtype=float)
    if _square(A):
        n = np.linalg.solve(A, np.array([1.0, 0.0, 0.0, 0.0]))
        t_lo, t_hi = -np.inf, np.inf
        for ni, (lo, hi) in zip(n.tolist(), rng.tolist()):
            if ni > 0.0:
                t_lo, t_hi = max(t_lo, lo / ni), min(t_hi, hi / ni)
            elif ni < 0.0:
                t_lo, t_hi = max(t_lo, hi / ni), min(t_hi, lo / ni)
            elif not lo - FEASIBILITY_TOL <= 0.0 <= hi + FEASIBILITY_TOL:
                return 0.0
        return float(t_hi) if t_lo <= t_hi + FEASIBILITY_TOL else 0.0
    from scipy.optimize import linprog  # local: scipy (heavy) only for more than four actuators

    res = linprog(-A[0], A_eq=A[1:], b_eq=np.zeros(3), bounds=[(float(lo), float(hi)) for lo, hi in rng], method="highs")
    return float(-res.fun) if res.status == 0 else 0.0


def hover_controls(A: np.ndarray, rng: np.ndarray, weight_n: float) -> np.ndarray | None:
    """Controls that give u = m g and zero torque within the limits (the most central such
    point, by least squares from the middle of the ranges), or None when none exists. With four
    actuators the controls are A⁻¹(m g, 0, 0, 0), the only ones (closed form, no scipy).
    """
    A = np.asarray(A, dtype=float)[list(THESIS_ROWS)]  # (the torque rows' order changes no value: see THESIS_ROWS)
    target = np.array([weight_n, 0.0, 0.0, 0.0])
    if _square(A):
        lo, hi = np.asarray(rng, dtype=float).T
        f = np.linalg.solve(A, target)
        if np.all(f >= lo - FEASIBILITY_TOL) and np.all(f <= hi + FEASIBILITY_TOL):
            return np.clip(f, lo, hi)
        return None
    from scipy.optimize import linprog  # local: scipy (heavy) only for more than four actuators

    res = linprog(np.zeros(A.shape[1]), A_eq=A, b_eq=target, bounds=[(float(lo), float(hi)) for lo, hi in rng], method="highs")
    return None if res.status != 0 else np.asarray(res.x)


def _inseparable(A: np.ndarray) -> str:
    """Which axes the allocation cannot command independently (rank < 4)."""
    pairs = []
    rows = {ax: A[i] for i, ax in enumerate(AXES)}
    for i, a in enumerate(AXES):
        if np.allclose(rows[a], 0.0, atol=REL_TOL * max(1.0, np.abs(A).max())):
            return f"no actuator makes any {_AXIS_TEXT[a]} {'force' if a == 'u' else 'torque'}"
        for b in AXES[i + 1 :]:
            if np.linalg.matrix_rank(np.vstack([rows[a], rows[b]]), tol=REL_TOL * np.abs(A).max()) < 2:
                pairs.append(f"{_AXIS_TEXT[a]} and {_AXIS_TEXT[b]}")
    if pairs:
        return f"{pairs[0]}{' torques' if 'thrust' not in pairs[0] else ''} cannot be separated"
    return "the four axes (thrust, roll, pitch, yaw) are not independent"


def read_vehicle(
    model: mujoco.MjModel, name: str, frame: int, *, field: str = "vehicle", vehicle: str = "ardrone"
) -> tuple[VehicleParams, VehicleHandles]:
    """Read one vehicle back from the compiled model (see the module docstring).

    Args:
        model: the compiled scene.
        name: the vehicle's name (its MJCF prefix).
        frame: id of its free body (the body carrying the free joint).
        field: the scenario field named in errors.
        vehicle: the built-in name or file, recorded in the parameters.
    """
    jnts = [j for j in np.flatnonzero(model.jnt_bodyid == frame) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    if len(jnts) != 1:
        raise ConfigError(field, f"{name}: expected one free joint on the vehicle's free body, found {len(jnts)}")
    jnt = int(jnts[0])
    qadr, vadr = int(model.jnt_qposadr[jnt]), int(model.jnt_dofadr[jnt])
    bodies = subtree(model, frame)
    d = _frame_kinematics(model, frame, qadr)
    try:
        mass, com, inertia = mass_properties(model, bodies, d)
    except ValueError:
        raise ConfigError(field, f"{name}: the vehicle has no mass (no <inertial> and no geom with density)") from None
    # ---- actuators acting on the vehicle
    site_body = model.site_bodyid
    cols, ranges, acts, rotor_pos, yaw_c = [], [], [], [], []
    for a in range(model.nu):
        trn = int(model.actuator_trntype[a])
        aname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator {a}"
        tid = int(model.actuator_trnid[a, 0])
        if trn == int(mujoco.mjtTrn.mjTRN_SITE):
            on_vehicle = int(site_body[tid]) in bodies
        elif trn in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            on_vehicle = int(model.jnt_bodyid[tid]) in bodies
        elif trn == int(mujoco.mjtTrn.mjTRN_BODY):
            on_vehicle = tid in bodies
        else:
            on_vehicle = False
        mine = aname.startswith(f"{name}/")
        if not on_vehicle:
            if mine:
                raise ConfigError(field, f"{name}: actuator {aname!r} does not act on the vehicle's bodies")
            continue
        if trn != int(mujoco.mjtTrn.mjTRN_SITE):
            kind = _TRN_NAMES.get(trn, str(trn))
            raise ConfigError(field, f"{name}: actuator {aname!r} has a {kind} transmission; "
                                     "expected a site transmission (a rotor, or a wrench on one site)")
        if (int(model.actuator_gaintype[a]) != int(mujoco.mjtGain.mjGAIN_FIXED) or int(model.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_NONE)
                or model.actuator_gainprm[a, 0] == 0.0):
            raise ConfigError(field, f"{name}: actuator {aname!r}: expected a force actuator (a motor, or general with a fixed gain and no bias)")
        if not model.actuator_ctrllimited[a]:
            raise ConfigError(field, f"{name}: actuator {aname!r} has no ctrlrange; a rotor's thrust must be limited")
        R = d.site_xmat[tid].reshape(3, 3)
        g = model.actuator_gear[a] * model.actuator_gainprm[a, 0]
        if not np.isfinite(g).all() or np.abs(g).max() > MAX_ACTUATOR_GAIN:
            raise ConfigError(field, f"{name}: actuator {aname!r}: its gear times gain is "
                                     f"{[float(f'{x:.3g}') for x in g]}; expected finite numbers of at most "
                                     f"{MAX_ACTUATOR_GAIN:g} (N or N m per unit of control)")
        lo, hi = (float(x) for x in model.actuator_ctrlrange[a])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(field, f"{name}: actuator {aname!r}: expected a finite ctrlrange, got ({lo:g}, {hi:g})")
        F = R @ g[:3]
        T = R @ g[3:] + np.cross(d.site_xpos[tid] - com, F)
        scale = max(np.linalg.norm(F), np.linalg.norm(T), 1e-300)
        if math.hypot(F[0], F[1]) > REL_TOL * scale * 1e3:
            raise ConfigError(field, f"{name}: actuator {aname!r} pushes sideways (force {F.round(6).tolist()} in body axes); "
                                     "expected thrust along body z (tilted rotors are not supported)")
        cols.append((F[2], T[0], T[1], T[2]))
        ranges.append((lo, hi))
        acts.append(a)
        if abs(F[2]) > 0:
            rotor_pos.append(d.site_xpos[tid] - com)
            yaw_c.append(g[5] / g[2] if g[2] else 0.0)
    if not acts:
        raise ConfigError(field, f"{name}: no actuator acts on the vehicle")
    A = np.array(cols).T
    rng = np.array(ranges)
    rank = np.linalg.matrix_rank(A, tol=REL_TOL * np.abs(A).max())
    if rank < 4:
        why = _inseparable(A)
        signs = ", ".join("+" if c > 0 else ("−" if c < 0 else "0") for c in yaw_c)
        extra = f": rotor yaw signs ({signs})" if len(yaw_c) == len(acts) and yaw_c else ""
        raise ConfigError(field, f"{name}: {why}{extra}; the allocation matrix has rank {rank} < 4")
    weight = mass * float(-model.opt.gravity[2])
    umax = max_collective_thrust(A, rng)
    if hover_controls(A, rng, weight) is None:
        raise ConfigError(field, f"{name}: cannot hover: m g = {weight:.4g} N with zero torque is beyond the actuators' limits "
                                 f"(largest thrust {umax + 0.0:.4g} N)")
    if umax < MIN_THRUST_TO_WEIGHT * weight:
        raise ConfigError(field, f"{name}: thrust-to-weight {umax / weight:.2f} is below {MIN_THRUST_TO_WEIGHT} "
                                 f"(largest thrust {umax + 0.0:.4g} N, weight {weight:.4g} N): too little thrust to manoeuvre")
    # ---- layout (for the record, and the "+" fast path of the mixer)
    n_rot = len(rotor_pos)
    layout = "other"
    arm = yaw = 0.0
    if n_rot == len(acts) and n_rot >= 3:
        rp = np.array(rotor_pos)
        arms = np.hypot(rp[:, 0], rp[:, 1])
        cabs = np.abs(yaw_c)
        arm = float(arms[0]) if np.all(arms == arms[0]) else float(arms.mean())
        yaw = float(cabs[0]) if np.all(cabs == cabs[0]) else float(cabs.mean())
        ang = np.degrees(np.arctan2(rp[:, 1], rp[:, 0])) % 90.0
        if n_rot == 4 and np.allclose(np.minimum(ang, 90.0 - ang), 0.0, atol=1e-6):
            layout = "+"
        elif n_rot == 4 and np.allclose(ang, 45.0, atol=1e-6):
            layout = "x"
        elif n_rot == 6:
            layout = "hexa"
    elif n_rot == 1 and len(acts) == 4:
        layout = "wrench"
    # ---- collision hull about the COM
    geoms = [int(g) for g in np.flatnonzero(np.isin(model.geom_bodyid, bodies))]
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    if not colliding:
        raise ConfigError(field, f"{name}: the vehicle has no colliding geom (contype or conaffinity)")
    radius, half_h, biggest = _hull(model, d, colliding, com)
    f_hi = float(rng[:, 1].max())
    params = VehicleParams(
        name=name,
        mass_kg=float(mass),
        inertia_kgm2=(float(inertia[0, 0]), float(inertia[1, 1]), float(inertia[2, 2])),
        arm_m=arm,
        yaw_coeff_m=yaw,
        f_max_n=f_hi,
        radius_m=radius,
        half_height_m=half_h,
        gravity_mps2=float(-model.opt.gravity[2]),
        inertia_tensor_kgm2=tuple(float(x) for x in inertia.ravel()),
        com_m=tuple(float(x) for x in com),  # type: ignore[arg-type]
        allocation=tuple(tuple(float(x) for x in row) for row in A),
        ctrl_range=tuple((float(lo), float(hi)) for lo, hi in rng),
        layout=layout,
        vehicle=vehicle,
        max_thrust_n=umax,
    )
    children = [b for b in bodies if b != frame and int(model.body_parentid[b]) == frame]
    core = max(children, key=lambda b: model.body_subtreemass[b]) if children else frame
    handles = VehicleHandles(
        name=name,
        qpos_adr=qadr,
        qvel_adr=vadr,
        ctrl_adr=tuple(acts),
        frame_body_id=frame,
        core_body_id=int(core),
        geom_ids=tuple(geoms),
        collision_geom_id=biggest,
    )
    return params, handles


def _hull(model: mujoco.MjModel, d: mujoco.MjData, geoms: Sequence[int], com: np.ndarray) -> tuple[float, float, int]:
    """(radius, half-height, largest geom) of the vertical cylinder about the COM that holds
    the geoms: exact for z-aligned cylinders, spheres and capsules, their bounding box otherwise.
    """
    radius = half = 0.0
    biggest, best = geoms[0], -1.0
    for g in geoms:
        R = d.geom_xmat[g].reshape(3, 3)
        c = d.geom_xpos[g] - com
        size = model.geom_size[g]
        t = int(model.geom_type[g])
        aligned = np.allclose(np.abs(R[:, 2]), (0.0, 0.0, 1.0), atol=1e-9)
        if t == int(mujoco.mjtGeom.mjGEOM_SPHERE):
            r, h = size[0], size[0]
        elif t == int(mujoco.mjtGeom.mjGEOM_CYLINDER) and aligned:
            r, h = size[0], size[1]
        elif t == int(mujoco.mjtGeom.mjGEOM_CAPSULE) and aligned:
            r, h = size[0], size[1] + size[0]
        else:  # the geom's box in its own frame (model.geom_aabb: centre, half sizes), turned
            ctr, hs = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hs + ctr
            pts = corners @ R.T + c
            rr = float(np.hypot(pts[:, 0], pts[:, 1]).max())
            hh = float(np.abs(pts[:, 2]).max())
            radius, half = max(radius, rr), max(half, hh)
            vol = float(np.prod(hs))
            if vol > best:
                biggest, best = g, vol
            continue
        radius = max(radius, float(math.hypot(c[0], c[1]) + r))
        half = max(half, float(abs(c[2]) + h))
        vol = float(r * r * h)
        if vol > best:
            biggest, best = g, vol
    return radius, half, biggest
