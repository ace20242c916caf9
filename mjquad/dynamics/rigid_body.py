"""The nonlinear rigid-body model of a vehicle, batched, with its discrete step and Jacobians
(docs/models.md#nonlinear-model): the model a nonlinear or sampling MPC predicts with.

State (13 numbers, one row per sample; conventions of docs/conventions.md)::

    x = (p [m], v [m/s], q, ω [rad/s])    indices 0:3, 3:6, 6:10, 10:13

p and v are the vehicle's **centre of mass** (COM) in the world frame (what
:func:`mjquad.dynamics.plant.read_state_into` reports), q the unit quaternion (w first) body →
world, ω the body angular velocity in the **body** frame (MuJoCo's free joint). The COM is the
state because the Newton–Euler equations separate there; :func:`state_from_mujoco` and
:func:`state_to_mujoco` convert from and to MuJoCo's free joint, whose qpos/qvel are the free
body's origin (p_com = p_o + R c, v_com = v_o + R (ω × c), c the COM in the free body's frame).

Input: the vehicle's m actuator controls (rotor thrusts [N] for a rotor vehicle; ``input_kind=
"actuators"``), mapped by its allocation matrix A (4 × m) to the wrench (u, τφ, τθ, τψ) [N, N m]
(the project's wrench order, docs/conventions.md), or the wrench itself (``input_kind="wrench"``).
With w = (u, τ) the collective thrust along body z and the body torques τ = (τφ, τθ, τψ) about
body x, y, z through the COM:

    ṗ = v
    m v̇ = R(q)·(0, 0, u) − m g e_z − k (v − w_air)      (k = 0 by default: no drag)
    q̇ = ½ q ⊗ (0, ω)
    I ω̇ = τ − ω × I ω

with m, I (the full tensor about the COM, body axes), c, A, the control limits and g read from
the vehicle (:class:`mjquad.model.vehicle.VehicleParams`), so it holds for any vehicle mjquad
flies: the built-in ones and a user's MJCF file.

Discrete step: classical RK4 at a step h with the input held (zero-order hold), then q
renormalised. RK4's local error is O(h⁵), MuJoCo's semi-implicit Euler's O(h²); per unit time
RK4's error is below Euler's at 2 ms for any h up to about (60·h_mj/λ³)^¼ (λ the fastest rate
of the motion): 0.1 s at λ = 10 rad/s. At :data:`MAX_STEP_S` = 0.02 s (a 50 Hz MPC) RK4 is
5·10³–10⁵ times more accurate than MuJoCo's Euler at 2 ms over 0.2 s of a fast turn
(docs/models.md#the-step; ``tests/test_rigid_body.py`` measures it).

Jacobians: analytic (the chain rule through the four RK4 stages, batched with numpy), in the
12-dimensional tangent (error state)

    δx = (δp, δv, δθ, δω),    x ⊞ δx = (p + δp, v + δv, q ⊗ Exp(δθ), ω + δω)

with δθ a rotation vector in the **body** frame (the frame of MuJoCo's own free-joint tangent);
:func:`state_plus`, :func:`state_minus`, :func:`tangent_basis` and :func:`tangent_projection` are
the maps between the two. Analytic rather than CasADi: no graph to build or call per sample,
exact (no finite-difference step), batched over N samples in one numpy call, and no dependency
(CasADi is not installed in mjquad's environment).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjquad.dynamics.state_space import (  # the state's algebra, re-exported: one import for the model's users
    _ROLL1,
    _ROLL2,
    OMEGA,
    POS,
    QUAT,
    STATE_SIZE,
    TANGENT_SIZE,
    VEL,
    _cross,
    _skew,
    _xi,
    mujoco_tangent_map,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_to_rotation,
    quat_xi,
    state_from_mujoco,
    state_minus,
    state_plus,
    state_to_mujoco,
    tangent_basis,
    tangent_projection,
)
from mjquad.model.vehicle import VehicleParams, hover_controls

__all__ = [
    "STATE_SIZE",
    "TANGENT_SIZE",
    "POS",
    "VEL",
    "QUAT",
    "OMEGA",
    "MAX_STEP_S",
    "INPUT_KINDS",
    "RigidBodyModel",
    "quat_multiply",
    "quat_exp",
    "quat_log",
    "quat_to_rotation",
    "quat_xi",
    "state_plus",
    "state_minus",
    "tangent_basis",
    "tangent_projection",
    "state_from_mujoco",
    "state_to_mujoco",
    "mujoco_tangent_map",
]

#: Largest RK4 step [s] this module is argued for (module docstring): a 50 Hz MPC's period.
MAX_STEP_S = 0.02
#: What a model's input is: the actuators' controls, or the wrench (u, τφ, τθ, τψ).
INPUT_KINDS = ("actuators", "wrench")


# ---------------------------------------------------------------------------- the model


@dataclasses.dataclass(frozen=True, eq=False)
class RigidBodyModel:
    """The nonlinear model of one vehicle (module docstring). Build it with :meth:`from_vehicle`.

    Every method takes one state (13,) or a batch (N, 13) with inputs (n_u,) or (N, n_u), and
    returns the same leading shape.

    Attributes:
        mass_kg: m [kg].
        inertia_kgm2: I (3, 3) about the COM, body axes [kg m²].
        com_m: the COM in the free body's frame [m] (for the MuJoCo conversions only).
        input_matrix: (4, n_u): the wrench (u, τφ, τθ, τψ) [N, N m] per unit of each input.
        input_low, input_high: (n_u,) the inputs' limits (the actuators' ctrlrange; ±inf for
            the wrench form).
        gravity_mps2: g [m/s²].
        drag_nspm: linear drag coefficient k [N s/m] (0: none).
        wind_mps: the air's velocity w_air (3,) [m/s], world frame (only with drag).
        input_kind: "actuators" or "wrench" (:data:`INPUT_KINDS`).
    """

    mass_kg: float
    inertia_kgm2: np.ndarray
    com_m: np.ndarray
    input_matrix: np.ndarray
    input_low: np.ndarray
    input_high: np.ndarray
    gravity_mps2: float
    drag_nspm: float = 0.0
    wind_mps: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    input_kind: str = "actuators"

    def __post_init__(self) -> None:
        I = np.asarray(self.inertia_kgm2, dtype=float).reshape(3, 3)
        B = np.asarray(self.input_matrix, dtype=float)
        if B.ndim != 2 or B.shape[0] != 4:
            raise ValueError(f"input_matrix must be 4 × n_u, got shape {B.shape}")
        if self.input_kind not in INPUT_KINDS:
            raise ValueError(f"input_kind must be one of {INPUT_KINDS}, got {self.input_kind!r}")
        for name, val in (("inertia_kgm2", I), ("com_m", np.asarray(self.com_m, dtype=float)), ("input_matrix", B),
                          ("input_low", np.asarray(self.input_low, dtype=float)),
                          ("input_high", np.asarray(self.input_high, dtype=float)),
                          ("wind_mps", np.asarray(self.wind_mps, dtype=float))):
            object.__setattr__(self, name, val)
        # derived, used on every call
        object.__setattr__(self, "_inertia_inv", np.linalg.inv(I))
        object.__setattr__(self, "_diagonal", bool(np.all(I == np.diag(np.diag(I)))))
        object.__setattr__(self, "_inertia_diag", np.diag(I).copy())
        object.__setattr__(self, "_inertia_inv_diag", 1.0 / np.diag(I))
        object.__setattr__(self, "_body_wrench", B)  # the wrench (u, τφ, τθ, τψ) is the body one (u, τx, τy, τz)

    @classmethod
    def from_vehicle(cls, params: VehicleParams, *, input_kind: str = "actuators", drag_nspm: float = 0.0,
                     wind_mps=(0.0, 0.0, 0.0)) -> "RigidBodyModel":
        """The model of a vehicle read from the compiled scene (:func:`mjquad.model.vehicle.read_vehicle`).

        Args:
            params: the vehicle (mass, full inertia tensor, COM, allocation, ctrl_range, g).
            input_kind: "actuators" (its m controls, through the allocation) or "wrench" (u, τφ, τθ, τψ).
            drag_nspm: linear drag k [N s/m] on the COM (0: none, the default).
            wind_mps: the air's velocity [m/s] (world frame) the drag is relative to.
        """
        if params.allocation is None or params.ctrl_range is None:
            raise ValueError(f"{params.name}: no allocation or ctrl_range (read the vehicle with read_vehicle)")
        I = (np.array(params.inertia_tensor_kgm2, dtype=float).reshape(3, 3) if params.inertia_tensor_kgm2 is not None
             else np.diag(params.inertia_kgm2))
        if input_kind == "wrench":
            B, lo, hi = np.eye(4), np.full(4, -np.inf), np.full(4, np.inf)
        else:
            rng = np.array(params.ctrl_range, dtype=float)
            B, lo, hi = np.array(params.allocation, dtype=float), rng[:, 0], rng[:, 1]
        return cls(mass_kg=float(params.mass_kg), inertia_kgm2=I, com_m=np.array(params.com_m, dtype=float),
                   input_matrix=B, input_low=lo, input_high=hi, gravity_mps2=float(params.gravity_mps2),
                   drag_nspm=float(drag_nspm), wind_mps=np.array(wind_mps, dtype=float), input_kind=input_kind)

    @property
    def input_size(self) -> int:
        """n_u: the number of inputs (m actuators, or 4 for the wrench form)."""
        return int(self.input_matrix.shape[1])

    def hover_input(self) -> np.ndarray:
        """Inputs (n_u,) that hover: u = m g, τ = 0, within the limits (the actuators' LP of
        :func:`mjquad.model.vehicle.hover_controls`; the wrench form: (m g, 0, 0, 0)).
        """
        if self.input_kind == "wrench":
            return np.array([self.mass_kg * self.gravity_mps2, 0.0, 0.0, 0.0])
        rng = np.stack([self.input_low, self.input_high], axis=1)
        f = hover_controls(self.input_matrix, rng, self.mass_kg * self.gravity_mps2)
        if f is None:
            raise ValueError("no inputs within the limits hover")
        return f

    def hover_state(self, pos_m=(0.0, 0.0, 0.0)) -> np.ndarray:
        """The state (13,) at rest, level, at ``pos_m`` [m]."""
        x = np.zeros(STATE_SIZE)
        x[POS] = pos_m
        x[6] = 1.0
        return x

    def wrench(self, inputs: np.ndarray) -> np.ndarray:
        """(u, τφ, τθ, τψ) [N, N m] (..., 4) of inputs (..., n_u), unclipped."""
        return np.asarray(inputs, dtype=float) @ self.input_matrix.T

    def clip(self, inputs: np.ndarray) -> np.ndarray:
        """Inputs clipped to their limits (what MuJoCo does with ctrlrange)."""
        return np.clip(inputs, self.input_low, self.input_high)

    # ------------------------------------------------------------------------ dynamics

    def _rhs(self, s: np.ndarray, w: np.ndarray) -> np.ndarray:
        """ẋ (13, N) of states s (13, N) and body wrenches w (4, N) = (u, τx, τy, τz).

        Written for few numpy calls on whole (3, N) blocks: at N = 1000 each call costs about
        as much as its arithmetic.
        """
        out = np.empty_like(s)
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        qv, om = s[7:10], s[10:13]
        out[0:3] = s[3:6]
        a = w[0] * (2.0 / self.mass_kg)  # 2 u / m: R e_z = (2(qx qz + qw qy), 2(qy qz − qw qx), 1 − 2(qx² + qy²))
        np.multiply(qx * qz + qw * qy, a, out=out[3])
        np.multiply(qy * qz - qw * qx, a, out=out[4])
        out[5] = w[0] * (1.0 / self.mass_kg) - self.gravity_mps2 - a * (qx * qx + qy * qy)
        if self.drag_nspm:
            out[3:6] -= (self.drag_nspm / self.mass_kg) * (s[3:6] - self.wind_mps[:, None])
        hw = 0.5 * om  # q̇ = ½ q ⊗ (0, ω) = ½ (−q_v·ω, q_w ω + q_v × ω)
        out[6] = -(hw * qv).sum(axis=0)
        out[7:10] = qw * hw + _cross(qv, hw)
        h = self._inertia_diag[:, None] * om if self._diagonal else self.inertia_kgm2 @ om  # I ω
        t = w[1:4] - _cross(om, h)  # τ − ω × I ω
        out[10:13] = self._inertia_inv_diag[:, None] * t if self._diagonal else self._inertia_inv @ t
        return out

    def _body_wrench_of(self, inputs: np.ndarray, clip: bool) -> np.ndarray:
        """(4, N) body wrenches (u, τx, τy, τz) of inputs (N, n_u)."""
        if clip:
            inputs = self.clip(inputs)
        return self._body_wrench @ np.asarray(inputs, dtype=float).T

    def dynamics(self, x: np.ndarray, inputs: np.ndarray, *, clip: bool = True) -> np.ndarray:
        """ẋ (..., 13) [SI] at states x (..., 13) and inputs (..., n_u) (clipped to their limits
        unless ``clip`` is False).
        """
        x2, u2, shape = _batch(x, inputs, self.input_size)
        return self._rhs(x2.T.copy(), self._body_wrench_of(u2, clip)).T.reshape(shape)

    def _rk4(self, s: np.ndarray, w: np.ndarray, dt_s: float) -> np.ndarray:
        """One RK4 step (13, N) → (13, N), quaternion renormalised."""
        h2, h6 = 0.5 * dt_s, dt_s / 6.0
        k = self._rhs(s, w)
        acc = k.copy()
        k = self._rhs(s + h2 * k, w)
        acc += 2.0 * k
        k = self._rhs(s + h2 * k, w)
        acc += 2.0 * k
        acc += self._rhs(s + dt_s * k, w)
        acc *= h6
        acc += s
        acc[6:10] /= np.sqrt((acc[6:10] * acc[6:10]).sum(axis=0))
        return acc

    @property
    def body_wrench_matrix(self) -> np.ndarray:
        """(4, n_u): the body wrench (u [N], τx, τy, τz [N m]) per unit of each input."""
        return self._body_wrench

    def step_columns(self, s: np.ndarray, w: np.ndarray, dt_s) -> np.ndarray:
        """One RK4 step of states as columns (13, N) under body wrenches (4, N) (u, τx, τy, τz),
        each column with its own step ``dt_s`` [s] (a scalar or (N,)), q renormalised: the
        kernel of :meth:`step`, for callers that batch their own columns (any dtype numpy's
        arithmetic takes, complex included, for complex-step derivatives).
        """
        return self._rk4(s, w, dt_s)

    def step(self, x: np.ndarray, inputs: np.ndarray, dt_s: float, *, clip: bool = True) -> np.ndarray:
        """x after ``dt_s`` [s] with ``inputs`` held (RK4, q renormalised), shapes as x.

        Args:
            x: states (13,) or (N, 13).
            inputs: (n_u,) or (N, n_u) (one row may serve every state).
            dt_s: the step h [s] (argued up to :data:`MAX_STEP_S`).
            clip: clip the inputs to their limits first (MuJoCo's ctrlrange does).
        """
        x2, u2, shape = _batch(x, inputs, self.input_size)
        return self._rk4(x2.T.copy(), self._body_wrench_of(u2, clip), dt_s).T.reshape(shape)

    def rollout(self, x0: np.ndarray, inputs: np.ndarray, dt_s: float, *, clip: bool = True) -> np.ndarray:
        """States (K + 1, N, 13) from x0 (N, 13) under inputs (K, N, n_u) held for ``dt_s``
        [s] each (K RK4 steps; the state stays in one (13, N) array between steps).
        """
        x0 = np.atleast_2d(np.asarray(x0, dtype=float))
        inputs = np.asarray(inputs, dtype=float)
        if inputs.ndim == 2:
            inputs = inputs[:, None, :]
        n_k = inputs.shape[0]
        inputs = np.broadcast_to(inputs, (n_k, x0.shape[0], self.input_size))
        if clip:
            inputs = self.clip(inputs)
        w = np.einsum("ij,knj->kin", self._body_wrench, inputs)  # (K, 4, N)
        out = np.empty((n_k + 1, STATE_SIZE, x0.shape[0]))
        out[0] = x0.T
        for k in range(n_k):
            out[k + 1] = self._rk4(out[k], w[k], dt_s)
        return out.transpose(0, 2, 1)

    def rollout_closed_loop(self, x0: np.ndarray, law, *, n_steps: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """A batch rolled out under a feedback law evaluated at each step's start and held for the
        step (a controller running at 1/``dt_s``), in the state-major layout the model integrates in.

        Args:
            x0: the initial state (13,), shared by the N rollouts.
            law: ``law(k, s)`` → the inputs (n_u, N) of step k at the states s (13, N); they are
                clipped to the limits.
            n_steps: K.
            dt_s: the step [s] (RK4, argued up to :data:`MAX_STEP_S`).

        Returns:
            (states (K + 1, 13, N), the clipped inputs applied (K, n_u, N)); N is the number of
            columns the law returns at k = 0.
        """
        s = np.asarray(x0, dtype=float).reshape(STATE_SIZE, 1)
        f = np.clip(law(0, np.repeat(s, 1, axis=1)), self.input_low[:, None], self.input_high[:, None])
        n = f.shape[1]
        out = np.empty((n_steps + 1, STATE_SIZE, n))
        inputs = np.empty((n_steps, self.input_size, n))
        out[0] = s
        fast = self._diagonal and not self.drag_nspm
        for k in range(n_steps):
            if k:
                f = np.clip(law(k, out[k]), self.input_low[:, None], self.input_high[:, None])
            inputs[k] = f
            if fast:
                self._rk4_held(out[k], self._body_wrench @ f, dt_s, out[k + 1])
            else:
                out[k + 1] = self._rk4(out[k], self._body_wrench @ f, dt_s)
        return out, inputs

    def _rk4_held(self, s: np.ndarray, w: np.ndarray, dt_s: float, out: np.ndarray) -> None:
        """:meth:`_rk4` into ``out`` for a diagonal inertia without drag, with what depends only on
        the wrench (held over the step) computed once, not at each of the four stages: the same
        arithmetic in fewer numpy calls (a batched rollout of a few hundred samples costs its
        calls more than its arithmetic). Agrees with :meth:`_rk4` to rounding.
        """
        m, g = self.mass_kg, self.gravity_mps2
        a2 = w[0] * (2.0 / m)  # 2u/m
        az = w[0] * (1.0 / m) - g
        I = self._inertia_diag
        tau = w[1:4] * self._inertia_inv_diag[:, None]  # I⁻¹τ
        gyro = ((I[_ROLL2] - I[_ROLL1]) * self._inertia_inv_diag)[:, None]  # (ω × Iω)_i / I_i = gyro_i ω_j ω_k
        h2, h6 = 0.5 * dt_s, dt_s / 6.0
        acc = np.empty_like(s)
        x = s
        k = np.empty_like(s)
        for stage, c in enumerate((h2, h2, dt_s, 0.0)):
            qw, qx, qy, qz = x[6], x[7], x[8], x[9]
            k[0:3] = x[3:6]
            np.multiply(qx * qz + qw * qy, a2, out=k[3])
            np.multiply(qy * qz - qw * qx, a2, out=k[4])
            k[5] = az - a2 * (qx * qx + qy * qy)
            hw = 0.5 * x[10:13]
            qv = x[7:10]
            k[6] = -(hw * qv).sum(axis=0)
            k[7:10] = qw * hw + (qv[_ROLL1] * hw[_ROLL2] - qv[_ROLL2] * hw[_ROLL1])
            om = x[10:13]
            k[10:13] = tau - gyro * (om[_ROLL1] * om[_ROLL2])
            if stage == 0:
                acc[:] = k
            elif stage < 3:
                acc += 2.0 * k
            else:
                acc += k
            if c:
                x = s + c * k
        acc *= h6
        acc += s
        acc[6:10] /= np.sqrt((acc[6:10] * acc[6:10]).sum(axis=0))
        out[:] = acc

    # ------------------------------------------------------------------------ Jacobians

    def _rhs_jacobians(self, s: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """∂ẋ/∂x (N, 13, 13) and ∂ẋ/∂w (N, 13, 4) (w the body wrench (u, τx, τy, τz))."""
        n = s.shape[1]
        F = np.zeros((n, STATE_SIZE, STATE_SIZE))
        G = np.zeros((n, STATE_SIZE, 4))
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        om = s[10:13].T  # (N, 3)
        idx = np.arange(3)
        F[:, idx, 3 + idx] = 1.0  # ṗ = v
        a = w[0] * (2.0 / self.mass_kg)
        # v̇ = (u/m) R e_z: R e_z = (2(qx qz + qw qy), 2(qy qz − qw qx), 1 − 2(qx² + qy²))
        F[:, 3, 6:10] = np.stack([a * qy, a * qz, a * qw, a * qx], -1)
        F[:, 4, 6:10] = np.stack([-a * qx, -a * qw, a * qz, a * qy], -1)
        F[:, 5, 6:10] = np.stack([np.zeros(n), -2.0 * a * qx, -2.0 * a * qy, np.zeros(n)], -1)
        if self.drag_nspm:
            F[:, 3 + idx, 3 + idx] = -self.drag_nspm / self.mass_kg
        G[:, 3, 0] = 2.0 * (qx * qz + qw * qy) / self.mass_kg
        G[:, 4, 0] = 2.0 * (qy * qz - qw * qx) / self.mass_kg
        G[:, 5, 0] = (1.0 - 2.0 * (qx * qx + qy * qy)) / self.mass_kg
        # q̇ = ½ Ω(ω) q = ½ Ξ(q) ω
        wx, wy, wz = om[:, 0], om[:, 1], om[:, 2]
        zero = np.zeros(n)
        F[:, 6:10, 6:10] = 0.5 * np.stack(
            [np.stack([zero, -wx, -wy, -wz], -1), np.stack([wx, zero, wz, -wy], -1),
             np.stack([wy, -wz, zero, wx], -1), np.stack([wz, wy, -wx, zero], -1)], axis=-2)
        F[:, 6:10, 10:13] = 0.5 * _xi(s[6:10].T)
        # ω̇ = I⁻¹ (τ − ω × I ω): ∂/∂ω = I⁻¹ ([I ω]× − [ω]× I)
        h = om @ self.inertia_kgm2.T
        F[:, 10:13, 10:13] = self._inertia_inv @ (_skew(h) - _skew(om) @ self.inertia_kgm2)
        G[:, 10:13, 1:4] = self._inertia_inv
        return F, G

    def jacobians(self, x: np.ndarray, inputs: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The step's Jacobians in the tangent: A = ∂(x⁺ ⊟ x̄⁺)/∂δx (..., 12, 12) and
        B = ∂(x⁺ ⊟ x̄⁺)/∂inputs (..., 12, n_u), at x (..., 13) and inputs (..., n_u), for the
        step :meth:`step` ``(x ⊞ δx, inputs, dt_s, clip=False)``: a model-based MPC keeps its
        inputs within their limits by constraints, so the Jacobian is of the unclipped step.
        """
        x2, u2, shape = _batch(x, inputs, self.input_size)
        s = x2.T.copy()
        w = self._body_wrench_of(u2, False)
        h, h2 = dt_s, 0.5 * dt_s
        eye = np.eye(STATE_SIZE)
        F1, G1 = self._rhs_jacobians(s, w)
        k1 = self._rhs(s, w)
        s2 = s + h2 * k1
        F2, G2 = self._rhs_jacobians(s2, w)
        k2 = self._rhs(s2, w)
        s3 = s + h2 * k2
        F3, G3 = self._rhs_jacobians(s3, w)
        k3 = self._rhs(s3, w)
        s4 = s + h * k3
        F4, G4 = self._rhs_jacobians(s4, w)
        k4 = self._rhs(s4, w)
        # stage derivatives: dk_i = F_i (dx + c_i dk_{i−1}) + G_i dw
        X1, W1 = F1, G1
        X2, W2 = F2 @ (eye + h2 * X1), F2 @ (h2 * W1) + G2
        X3, W3 = F3 @ (eye + h2 * X2), F3 @ (h2 * W2) + G3
        X4, W4 = F4 @ (eye + h * X3), F4 @ (h * W3) + G4
        Jx = eye + (h / 6.0) * (X1 + 2.0 * (X2 + X3) + X4)
        Jw = (h / 6.0) * (W1 + 2.0 * (W2 + W3) + W4)
        raw = s + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        norm = np.sqrt((raw[6:10] * raw[6:10]).sum(axis=0))
        x_next = raw.T.copy()
        x_next[:, QUAT] /= norm[:, None]
        # renormalisation: ∂(q/|q|)/∂q = (I − q̂ q̂ᵀ)/|q|, and P(q̂)'s 2 Ξ(q̂)ᵀ annihilates q̂: 1/|q|
        P = tangent_projection(x_next)
        P[:, 6:9, QUAT] /= norm[:, None, None]
        A = P @ Jx @ tangent_basis(x2)
        B = P @ Jw @ self._body_wrench
        return A.reshape(shape[:-1] + (TANGENT_SIZE, TANGENT_SIZE)), B.reshape(shape[:-1] + (TANGENT_SIZE, self.input_size))


def _batch(x: np.ndarray, inputs: np.ndarray, n_u: int) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """(x (N, 13), inputs (N, n_u), the output shape of x) for one state or a batch."""
    x = np.asarray(x, dtype=float)
    if x.shape[-1] != STATE_SIZE:
        raise ValueError(f"a state has {STATE_SIZE} numbers (p, v, q, ω), got shape {x.shape}")
    inputs = np.asarray(inputs, dtype=float)
    if inputs.shape[-1] != n_u:
        raise ValueError(f"the model takes {n_u} inputs, got shape {inputs.shape}")
    x2 = x.reshape(-1, STATE_SIZE)
    u2 = np.broadcast_to(inputs.reshape(-1, n_u), (x2.shape[0], n_u)) if inputs.size == n_u else inputs.reshape(-1, n_u)
    if u2.shape[0] != x2.shape[0]:
        raise ValueError(f"{x2.shape[0]} states but {u2.shape[0]} input rows")
    return x2, u2, x.shape

