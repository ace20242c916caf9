"""What a learned policy sees and commands: the one definition of the observation and of each
action space, shared by the Gymnasium environments (:mod:`mjquad.envs`) and the ``policy``
controller (:mod:`mjquad.control.policy`), so that a policy trained on an environment flies as
a controller on exactly the inputs it was trained on.

Observation (:func:`observation`; 15 float64 numbers, unbounded), from a vehicle's *measured*
state and its reference r:

=======  ==================================  =======
index    quantity                            unit
=======  ==================================  =======
0–2      position error p − r(t), world      m
3–5      velocity v, world                   m/s
6–8      Euler angles (φ, θ, ψ), Z-Y-X       rad
9–11     body rates ω = (p, q, r)            rad/s
12–14    reference preview r(t + 1 s) − r(t)  m
=======  ==================================  =======

Actions (:class:`ActionMap`; ``Box(-1, 1, (n,), float64)``, values outside [−1, 1] clipped):

- ``rotor_thrusts`` (n = the vehicle's actuators): each control across its ``ctrlrange``,
  f = lo + (a + 1)/2·(hi − lo), bypassing the mixer (:class:`~mjquad.control.base.RotorThrusts`);
- ``thrust_rates`` (n = 4): u = (a₀ + 1)/2·u_max [N] and body-rate set-points ω_d = a₁…₃·π rad/s,
  tracked at the physics rate by :class:`RateLoop`, τ̃ = (ω_d − ω)/τ_r with τ_r = 0.05 s;
- ``thrust_accels`` (n = 4): u = (a₀ + 1)/2·u_max [N], τ̃ = a₁…₃·τ̃_max [rad/s²] about body x, y, z
  (a :class:`~mjquad.control.base.Command`), τ̃_max the vehicle's authority at hover
  (:func:`attitude_authority`).

u_max is the vehicle's largest collective thrust (thrust-to-weight × m g). The spaces are written
as plain (low, high, shape) here (:func:`observation_bounds`, :meth:`ActionMap.bounds`); the
environments make Gymnasium ``Box`` es of them, and :func:`space_mismatch` compares a policy's
declared space (a Gymnasium ``Box``, as stable-baselines3 models carry) with them.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from mjquad.control.base import Command, Controller, ControllerContext, RotorThrusts
from mjquad.dynamics.mixer import make_mixer
from mjquad.dynamics.plant import VehicleState
from mjquad.model.vehicle import THESIS_ROWS, VehicleParams

__all__ = [
    "ACTIONS",
    "OBSERVATION_SIZE",
    "PREVIEW_S",
    "MAX_RATE_RADPS",
    "RATE_TIME_CONSTANT_S",
    "SpaceBounds",
    "observation",
    "observation_bounds",
    "attitude_authority",
    "RateLoop",
    "ActionMap",
    "format_bounds",
    "space_mismatch",
]

#: Action spaces (the environments' and the ``policy`` controller's ``action``).
ACTIONS = ("rotor_thrusts", "thrust_rates", "thrust_accels")
#: Length of the observation [-].
OBSERVATION_SIZE = 15
#: The observation's reference preview: r(t + PREVIEW_S) − r(t) [s].
PREVIEW_S = 1.0
#: Body-rate commands of ``thrust_rates``: |ω_d| ≤ MAX_RATE_RADPS per axis [rad/s] (half a
#: turn per second), tracked by the rate loop τ̃ = (ω_d − ω)/RATE_TIME_CONSTANT_S [s]
#: (torque gains I/τ_r per axis through the plant, τ = I·τ̃ + ω×Iω). 0.05 s is well inside the
#: attitude authority of the built-in vehicles (the ardrone: π/0.05 = 63 rad/s² of ≈ 78).
MAX_RATE_RADPS = math.pi
RATE_TIME_CONSTANT_S = 0.05


class SpaceBounds(NamedTuple):
    """A box space as plain data: every element within [low, high], float64."""

    low: float
    high: float
    shape: tuple[int, ...]


def observation(state: VehicleState, r: np.ndarray, r_ahead: np.ndarray) -> np.ndarray:
    """The observation (15,) of a vehicle in ``state`` (measured) with reference position
    ``r`` = r(t) and ``r_ahead`` = r(t + :data:`PREVIEW_S`) [m] (module docstring's table).
    """
    return np.concatenate([state.pos - r, state.vel, state.euler, state.omega, r_ahead - r])


def observation_bounds() -> SpaceBounds:
    """The observation space: 15 unbounded float64 numbers."""
    return SpaceBounds(-math.inf, math.inf, (OBSERVATION_SIZE,))


def attitude_authority(params: VehicleParams) -> np.ndarray:
    """Largest angular accelerations (τ̃φ, τ̃θ, τ̃ψ) [rad/s²] the vehicle can command about
    each body axis alone at hover thrust: the minimum-norm distribution of a pure torque
    (the allocation's pseudo-inverse) from the hover controls to the nearest actuator limit,
    over the principal inertia (``thrust_accels``' τ̃_max).
    """
    A = np.asarray(make_mixer(params).matrix, dtype=float)[list(THESIS_ROWS)]  # rows (u, τψ, τθ, τφ): the pseudo-inverse as it always was
    rng = params.ctrl_range if params.ctrl_range is not None else tuple((0.0, params.f_max_n) for _ in range(A.shape[1]))
    lo, hi = np.array([r[0] for r in rng], dtype=float), np.array([r[1] for r in rng], dtype=float)
    pinv = np.linalg.pinv(A)
    f_h = pinv @ np.array([params.hover_thrust_n, 0.0, 0.0, 0.0])
    out = []
    for row, inertia in ((3, params.inertia_kgm2[0]), (2, params.inertia_kgm2[1]), (1, params.inertia_kgm2[2])):
        d = pinv[:, row]
        room = [((hi[j] - f_h[j]) / d[j]) if d[j] > 0 else ((lo[j] - f_h[j]) / d[j]) for j in range(len(d)) if d[j] != 0]
        room += [((f_h[j] - lo[j]) / d[j]) if d[j] > 0 else ((f_h[j] - hi[j]) / d[j]) for j in range(len(d)) if d[j] != 0]
        out.append(min(abs(r) for r in room) / inertia)
    return np.array(out)


class RateLoop(Controller):
    """The inner body-rate loop of ``thrust_rates``, at the physics rate: holds (u [N],
    ω_d [rad/s]) set by :meth:`ActionMap.command` and commands τ̃ = (ω_d − ω)/τ_r
    (ω = W(η)·η̇, body axes).

    Args:
        time_constant_s: τ_r [s], the first-order time constant of each rate axis.
    """

    inner_loop = True
    uses_blas = False  # scalar arithmetic only

    def __init__(self, time_constant_s: float = RATE_TIME_CONSTANT_S):
        self.inv_tau = 1.0 / float(time_constant_s)
        self.thrust_n = 0.0
        self.rates = (0.0, 0.0, 0.0)

    def reset(self, ctx: ControllerContext) -> None:
        self.thrust_n = ctx.params.hover_thrust_n
        self.rates = (0.0, 0.0, 0.0)

    def compute(self, t: float, state: VehicleState, ref) -> None:
        return None

    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        p = dphi - sth * dpsi  # ω = W(η) η̇
        q = cphi * dtheta + sphi * cth * dpsi
        r = -sphi * dtheta + cphi * cth * dpsi
        k = self.inv_tau
        pd, qd, rd = self.rates
        return Command(self.thrust_n, k * (pd - p), k * (qd - q), k * (rd - r))


class ActionMap:
    """One action space of one vehicle: its size, its check and its map to a command.

    Args:
        kind: one of :data:`ACTIONS`.
        params: the vehicle (read back from the compiled model).

    Attributes:
        n: the action's length.
        lo, hi: the actuators' control ranges (``rotor_thrusts``) [N].
        max_thrust_n: u_max [N].
        max_accel_radps2: τ̃_max per body axis [rad/s²].
    """

    def __init__(self, kind: str, params: VehicleParams):
        if kind not in ACTIONS:
            raise ValueError(f"action: expected one of {list(ACTIONS)}, got {kind!r}")
        self.kind = kind
        A = make_mixer(params).matrix
        m = np.shape(A)[1]
        rng = params.ctrl_range if params.ctrl_range is not None else tuple((0.0, params.f_max_n) for _ in range(m))
        self.lo = np.array([r[0] for r in rng], dtype=float)
        self.hi = np.array([r[1] for r in rng], dtype=float)
        self.max_thrust_n = params.thrust_to_weight * params.hover_thrust_n
        self.max_accel_radps2 = attitude_authority(params)
        self.n = len(self.lo) if kind == "rotor_thrusts" else 4

    def bounds(self) -> SpaceBounds:
        """The action space: n numbers in [−1, 1]."""
        return SpaceBounds(-1.0, 1.0, (self.n,))

    def check(self, action: Any) -> np.ndarray:
        """``action`` as a float64 vector of length n, clipped to [−1, 1].

        Raises:
            ValueError: not n finite numbers (one line).
        """
        try:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (self.n,) or not np.isfinite(a).all():
            raise ValueError(f"action: expected {self.n} finite numbers in [-1, 1], got {action!r}")
        return np.clip(a, -1.0, 1.0)

    def command(self, a: np.ndarray, rate_loop: RateLoop | None = None) -> Command | RotorThrusts | None:
        """The command of a checked action ``a``: :class:`RotorThrusts`, a :class:`Command`, or
        (``thrust_rates``) None after setting ``rate_loop`` 's thrust and rate set-points.
        """
        kind = self.kind
        if kind == "rotor_thrusts":
            return RotorThrusts(self.lo + 0.5 * (a + 1.0) * (self.hi - self.lo))
        u = 0.5 * (a[0] + 1.0) * self.max_thrust_n
        if kind == "thrust_accels":
            m = self.max_accel_radps2
            return Command(u, a[1] * m[0], a[2] * m[1], a[3] * m[2])
        rate_loop.thrust_n = u
        rate_loop.rates = (a[1] * MAX_RATE_RADPS, a[2] * MAX_RATE_RADPS, a[3] * MAX_RATE_RADPS)
        return None


def format_bounds(b: SpaceBounds) -> str:
    """``b`` written as Gymnasium writes a Box (``Box(-1.0, 1.0, (4,), float64)``)."""
    return f"Box({float(b.low)}, {float(b.high)}, {tuple(b.shape)}, float64)"


def space_mismatch(space: Any, expected: SpaceBounds) -> bool:
    """Whether a declared space (a Gymnasium ``Box`` or anything with ``shape``, ``low`` and
    ``high``) differs from ``expected``: another shape or other bounds. The dtype is not
    compared (a float32 box of the same bounds holds the same actions, rounded).
    """
    shape = getattr(space, "shape", None)
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if shape is None or low is None or high is None or tuple(shape) != tuple(expected.shape):
        return True
    try:
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    except (TypeError, ValueError):
        return True
    return not (np.all(low == expected.low) and np.all(high == expected.high))
