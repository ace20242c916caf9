"""The flight envelope of a vehicle, and what a trajectory asks of it (docs/trajectories.md#the-envelope).

A quadrotor is differentially flat: along a trajectory r(t) it needs the specific thrust
f(t) = r̈(t) + g·e_z [m/s²] along its body z axis z_B = f/|f|, so the reference alone fixes

- the collective thrust m·|f| [N], hence the tilt acos(f_z/|f|) between z_B and the vertical;
- the body rate about roll/pitch |ż_B| [rad/s] (from the jerk);
- the angular acceleration about roll/pitch |α⊥| = |z̈_B + |ż_B|²·z_B| [rad/s²] (from the
  snap: z̈_B = α × z_B + ω × (ω × z_B), with ω ⊥ z_B for the part that tilts the thrust).

**The rule** (:func:`check_trajectory`, at ``prepare``, before anything is written). A trajectory
is accepted on a vehicle when, at every instant,

- m·|f| ≤ :data:`THRUST_FRACTION` × the largest collective thrust (``VehicleParams.max_thrust_n``):
  the rest is the feedback's and the torques' share (a rotor at full thrust cannot speed up to
  make a torque; a gust or a lag needs thrust beyond the reference's), and
- |α⊥| ≤ :data:`ANGULAR_FRACTION` × the vehicle's roll/pitch authority
  (:func:`angular_authority`): the attitude loop needs the other half to correct its errors.

With 80 % of the thrust, the largest steady tilt at constant altitude is acos(1/(0.8·T/W)):
49.9° on ``ardrone`` (T/W 1.94), 71.8° on ``heavy-x`` (T/W 4.0). A circle of radius 2 m at
5 m/s (12.5 m/s², 52° of tilt) asks ``heavy-x`` for 41 % of its thrust and is accepted; on
``ardrone`` it asks 84 % and is refused with one line naming the field, the vehicle, the time
and the numbers (exit 2).

The controllers' own limits (a tilt bound, a hover-linear model) are usually far inside this
envelope: a reference beyond them is flown (the controller saturates and lags), with a warning
(:func:`controller_limit_warnings`).

The derivatives are central differences of the reference's acceleration at
:data:`DIFFERENCE_STEP_S`: a reference whose jerk jumps (a start-up ramp of a circle) asks for a
step of body rate, which no attitude loop gives; at that step the jump is spread over about the
time constant of the attitude loops here (≥ 0.05 s, bandwidths of 8–20 rad/s), which is what a
vehicle can be asked for.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Sequence

import numpy as np

from mjquad.errors import ConfigError
from mjquad.model.vehicle import THESIS_ROWS, VehicleParams

__all__ = [
    "THRUST_FRACTION",
    "ANGULAR_FRACTION",
    "DIFFERENCE_STEP_S",
    "LINEAR_MODEL_TILT_DEG",
    "angular_authority",
    "Demand",
    "trajectory_demand",
    "EnvelopeError",
    "check_trajectory",
    "controller_limit_warnings",
]

#: Fraction of the vehicle's largest collective thrust a reference may ask for [-] (module docstring).
THRUST_FRACTION = 0.8
#: Fraction of the vehicle's roll/pitch angular authority a reference may ask for [-].
ANGULAR_FRACTION = 0.5
#: Step of the central differences that give the jerk and the snap [s] (module docstring).
DIFFERENCE_STEP_S = 0.05
#: Largest tilt [deg] at which a hover-linear model's tilt-to-acceleration map θ ≈ a/g holds
#: within 10 %: tan(30°)/(30° in rad) = 1.10. A controller built on it warns beyond.
LINEAR_MODEL_TILT_DEG = 30.0

#: Rows of the allocation matrix in the thesis' order (u, τψ, τθ, τφ) for the (yaw, pitch, roll)
#: torques: the LPs below take it in that order (mjquad.model.vehicle.THESIS_ROWS), as they always have.
_ROW = {"yaw": 1, "pitch": 2, "roll": 3}
#: Index of each axis in the diagonal of the inertia tensor (Ixx, Iyy, Izz).
_INERTIA = {"roll": 0, "pitch": 1, "yaw": 2}


@functools.lru_cache(maxsize=64)
def _torque_authority(allocation: tuple, ctrl_range: tuple, weight_n: float, row: int) -> float:
    """Largest |τ| about one axis [N m] at hover thrust with the other torques zero: an LP."""
    from scipy.optimize import linprog

    A = np.asarray(allocation, dtype=float)[list(THESIS_ROWS)]
    bounds = [(float(lo), float(hi)) for lo, hi in ctrl_range]
    others = [i for i in range(4) if i != row]
    b_eq = np.zeros(3)
    b_eq[0] = weight_n  # row 0 (thrust) is always among the others
    best = np.inf
    for sign in (1.0, -1.0):  # the authority is the smaller of the two directions
        res = linprog(-sign * A[row], A_eq=A[others], b_eq=b_eq, bounds=bounds, method="highs")
        best = min(best, float(-res.fun) if res.status == 0 else 0.0)
    return max(best, 0.0)


def angular_authority(params: VehicleParams) -> dict[str, float]:
    """The angular acceleration [rad/s²] the vehicle can give about roll, pitch and yaw.

    Per axis: the largest torque about it, in either direction (the smaller), that the actuators
    give within their ``ctrlrange`` while the total thrust stays m·g and the other two torques
    zero, over the moment of inertia about that axis (the diagonal of the tensor about the COM).
    A vehicle read without an allocation matrix (a hand-written :class:`VehicleParams`) is taken
    to be the "+" quadrotor its fields describe.
    """
    if params.allocation is None:
        from mjquad.dynamics.mixer import Mixer

        allocation = tuple(map(tuple, Mixer(params).matrix))
        rng = tuple((0.0, params.f_max_n) for _ in range(4))
    else:
        allocation, rng = params.allocation, params.ctrl_range
    out = {}
    for axis, row in _ROW.items():
        tau = _torque_authority(allocation, tuple(map(tuple, rng)), params.hover_thrust_n, row)
        out[axis] = tau / params.inertia_kgm2[_INERTIA[axis]]
    return out


@dataclasses.dataclass(frozen=True)
class Demand:
    """What a reference asks of a vehicle at ``times`` (module docstring); arrays of shape (n,).

    Attributes:
        times_s: the instants [s].
        specific_thrust_mps2: |r̈ + g·e_z| [m/s²] (the collective thrust over the mass).
        tilt_rad: angle of the thrust direction to the vertical [rad].
        rate_radps: |ż_B|, the roll/pitch body rate [rad/s].
        angular_acc_radps2: |α⊥|, the roll/pitch angular acceleration [rad/s²].
    """

    times_s: np.ndarray
    specific_thrust_mps2: np.ndarray
    tilt_rad: np.ndarray
    rate_radps: np.ndarray
    angular_acc_radps2: np.ndarray


def trajectory_demand(ref: Any, times: Sequence[float], gravity_mps2: float) -> Demand:
    """The :class:`Demand` of the reference ``ref`` (its ``sample(times)`` → (pos, vel, acc)) at ``times`` [s]."""
    t = np.asarray(times, dtype=float).reshape(-1)
    h = DIFFERENCE_STEP_S
    acc = [ref.sample(t + k * h)[2] for k in (-1.0, 0.0, 1.0)]
    g = np.array([0.0, 0.0, gravity_mps2])
    f = [a + g for a in acc]
    n = [np.linalg.norm(x, axis=1) for x in f]
    z = [x / nn[:, None] for x, nn in zip(f, n)]
    dz = (z[2] - z[0]) / (2.0 * h)
    ddz = (z[2] - 2.0 * z[1] + z[0]) / (h * h)
    rate = np.linalg.norm(dz, axis=1)
    alpha = np.linalg.norm(ddz + (rate**2)[:, None] * z[1], axis=1)
    tilt = np.arccos(np.clip(z[1][:, 2], -1.0, 1.0))
    return Demand(t, n[1], tilt, rate, alpha)


class EnvelopeError(ConfigError):
    """A reference the vehicle cannot fly (beyond :data:`THRUST_FRACTION` of its thrust or
    :data:`ANGULAR_FRACTION` of its angular authority): a ConfigError (exit 2).
    """


def check_trajectory(params: VehicleParams, demand: Demand, *, where: str, what: str) -> None:
    """Refuse (:class:`EnvelopeError`, one line naming ``where``) a :class:`Demand` beyond the
    vehicle's envelope; ``what`` names the reference (``the circle``).
    """
    max_thrust = params.thrust_to_weight * params.hover_thrust_n
    need = params.mass_kg * demand.specific_thrust_mps2
    k = int(np.argmax(need))
    if need[k] > THRUST_FRACTION * max_thrust:
        raise EnvelopeError(
            where,
            f"{what} needs {need[k]:.3g} N of thrust ({need[k] / params.hover_thrust_n:.2f} g, a tilt of "
            f"{math.degrees(demand.tilt_rad[k]):.1f} deg) at t = {demand.times_s[k]:.2f} s, "
            f"{need[k] / max_thrust:.0%} of what {params.vehicle}'s rotors give; expected at most {THRUST_FRACTION:.0%} "
            f"(thrust-to-weight {params.thrust_to_weight:.2f}: at most "
            f"{math.degrees(math.acos(min(1.0, 1.0 / (THRUST_FRACTION * params.thrust_to_weight)))):.1f} deg of steady tilt)",
        )
    a = angular_authority(params)
    alpha_max = ANGULAR_FRACTION * min(a["roll"], a["pitch"])
    k = int(np.argmax(demand.angular_acc_radps2))
    if demand.angular_acc_radps2[k] > alpha_max:
        raise EnvelopeError(
            where,
            f"{what} needs an angular acceleration of {demand.angular_acc_radps2[k]:.3g} rad/s² about roll/pitch "
            f"at t = {demand.times_s[k]:.2f} s (its jerk and snap); expected at most {alpha_max:.3g} rad/s², "
            f"{ANGULAR_FRACTION:.0%} of {params.vehicle}'s authority ({min(a['roll'], a['pitch']):.3g} rad/s²)",
        )


def controller_limit_warnings(limits: Sequence[tuple[str, float]], demand: Demand, *, who: str) -> list[str]:
    """One line for each of a controller's tilt limits (``limits``: (what, limit [deg])) that the
    :class:`Demand` exceeds, naming ``who`` (vehicle and controller), the limit and the first time.
    """
    out = []
    tilt_deg = np.degrees(demand.tilt_rad)
    for what, limit_deg in limits:
        over = np.flatnonzero(tilt_deg > limit_deg)
        if len(over):
            k = int(over[0])
            out.append(f"{who}: the reference needs {tilt_deg.max():.1f} deg of tilt, beyond {what} ({limit_deg:.1f} deg) "
                       f"from t = {demand.times_s[k]:.2f} s on; the controller will saturate and lag")
    return out
