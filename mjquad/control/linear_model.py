"""Linear models about hover (docs/models.md#linear-hover-model) and their zero-order-hold discretisation.

Continuous time, linearised about hover (level, at rest, u = m·g):

- Attitude (thesis §2.5–2.6): x_R = (φ, θ, ψ, φ̇, θ̇, ψ̇) [rad, rad/s], u_R = (τ̃φ, τ̃θ, τ̃ψ)
  [rad/s²] (the angular-acceleration commands the plant interface turns into torques),
  A_R = [[0, I3], [0, 0]], B_R = [[0], [I3]], C_R = [I3, 0].
- Position (thesis §2.7–2.8, ψ = 0): x_T = (x, y, z, ẋ, ẏ, ż) [m, m/s], u_T = (φ, θ, δf)
  [rad, rad, N] with δf = u − m·g: ẍ = g·θ, ÿ = −g·φ, z̈ = δf/m, so
  A_T = [[0, I3], [0, 0]], C_T = [I3, 0] and B_T = [[0], [[0, g, 0], [−g, 0, 0], [0, 0, 1/m]]].

:func:`hover_model` composes both into the 12-state model of the whole vehicle (the angles
of x_R are the tilt inputs of x_T), in MuJoCo's tangent-space order, which is what
``mujoco.mjd_transitionFD`` linearises (the test holds them against each other).

:func:`zoh` discretises ẋ = A·x + B·u with the input held over each period T:
A_d = e^{A T}, B_d = ∫₀ᵀ e^{A s} ds · B, both read off one matrix exponential of the augmented
matrix [[A, B], [0, 0]]·T (Van Loan), so nothing is inverted and A may be singular (it is: both
models are chains of integrators).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

from mjquad.errors import ConfigError
from mjquad.model.vehicle import VehicleParams

__all__ = [
    "ATTITUDE_STATES",
    "ATTITUDE_INPUTS",
    "ATTITUDE_OUTPUTS",
    "POSITION_STATES",
    "POSITION_INPUTS",
    "POSITION_OUTPUTS",
    "LinearModel",
    "zoh",
    "attitude_model",
    "position_model",
    "with_acceleration_disturbance",
    "hover_model",
    "attitude_model_discrete",
    "position_model_discrete",
]

#: Names of the attitude model's states, inputs and outputs (units in brackets).
ATTITUDE_STATES = ("phi [rad]", "theta [rad]", "psi [rad]", "dphi [rad/s]", "dtheta [rad/s]", "dpsi [rad/s]")
ATTITUDE_INPUTS = ("acc_phi [rad/s^2]", "acc_theta [rad/s^2]", "acc_psi [rad/s^2]")
ATTITUDE_OUTPUTS = ("phi [rad]", "theta [rad]", "psi [rad]")
#: Names of the position model's states, inputs and outputs.
POSITION_STATES = ("x [m]", "y [m]", "z [m]", "vx [m/s]", "vy [m/s]", "vz [m/s]")
POSITION_INPUTS = ("phi [rad]", "theta [rad]", "delta_f [N]")
POSITION_OUTPUTS = ("x [m]", "y [m]", "z [m]")


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """A linear time-invariant model x' = A·x + B·u, y = C·x.

    Continuous (ẋ = …) when ``dt_s`` is None, discrete (x(k+1) = …) at period ``dt_s`` [s]
    otherwise.

    Attributes:
        A: (n, n) state matrix.
        B: (n, m) input matrix.
        C: (p, n) output matrix.
        dt_s: sampling period [s], or None for continuous time.
        states, inputs, outputs: names with units, for messages and plots.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt_s: float | None = None
    states: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        A, B, C = (np.array(M, dtype=float) for M in (self.A, self.B, self.C))
        for M in (A, B, C):
            M.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        n = A.shape[0]
        if A.ndim != 2 or A.shape != (n, n):
            raise ConfigError("A", f"expected a square matrix, got shape {A.shape}")
        if B.ndim != 2 or B.shape[0] != n:
            raise ConfigError("B", f"expected shape ({n}, m), got {B.shape}")
        if C.ndim != 2 or C.shape[1] != n:
            raise ConfigError("C", f"expected shape (p, {n}), got {C.shape}")
        for name, M in (("A", A), ("B", B), ("C", C)):
            if not np.isfinite(M).all():
                raise ConfigError(name, "expected finite entries")
        if self.dt_s is not None and not (np.isfinite(self.dt_s) and self.dt_s > 0):
            raise ConfigError("dt_s", f"expected a positive sampling period [s], got {self.dt_s!r}")

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def discretise(self, dt_s: float) -> "LinearModel":
        """Zero-order-hold discretisation at period ``dt_s`` [s] (see :func:`zoh`)."""
        if self.dt_s is not None:
            raise ConfigError("dt_s", "the model is already discrete")
        Ad, Bd = zoh(self.A, self.B, dt_s)
        return dataclasses.replace(self, A=Ad, B=Bd, dt_s=float(dt_s))


def zoh(A: np.ndarray, B: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of ẋ = A·x + B·u at period ``dt_s`` [s].

    exp([[A, B], [0, 0]]·T) = [[A_d, B_d], [0, I]] (Van Loan, 1978).

    Args:
        A: (n, n) continuous state matrix.
        B: (n, m) continuous input matrix.
        dt_s: sampling period T [s], > 0.

    Returns:
        (A_d, B_d): the discrete matrices, (n, n) and (n, m).
    """
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ConfigError("dt_s", f"expected a positive sampling period [s], got {dt_s!r}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    # the exponential of the augmented matrix [[A, B], [0, 0]]·T, built and sliced exactly as
    # scipy.signal.cont2discrete(method="zoh") does (bit-identical; importing scipy.signal costs ~1 s)
    em = np.vstack((np.hstack((A, B)), np.zeros((m, n + m))))
    ms = scipy.linalg.expm(dt_s * em)[:n, :]
    return np.ascontiguousarray(ms[:, :n]), np.ascontiguousarray(ms[:, n:])


def _double_integrator(acc_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A = [[0, I3], [0, 0]], B = [[0], [acc_rows]], C = [I3, 0] for three axes."""
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    B = np.zeros((6, acc_rows.shape[1]))
    B[3:, :] = acc_rows
    C = np.zeros((3, 6))
    C[:, :3] = np.eye(3)
    return A, B, C


def attitude_model(params: VehicleParams) -> LinearModel:
    """The continuous attitude model (A_R, B_R, C_R) of docs/models.md#attitude-model.

    Its input is the angular acceleration τ̃ [rad/s²] (the plant interface applies
    τ = I·τ̃ + ω × (I·ω)), so the vehicle's inertia does not appear; ``params`` is taken for
    symmetry with :func:`position_model` and to check it is a vehicle's parameter set.
    """
    if not isinstance(params, VehicleParams):
        raise TypeError(f"expected VehicleParams, got {type(params).__name__}")
    A, B, C = _double_integrator(np.eye(3))
    return LinearModel(A, B, C, None, ATTITUDE_STATES, ATTITUDE_INPUTS, ATTITUDE_OUTPUTS)


def position_model(params: VehicleParams) -> LinearModel:
    """The continuous position model (A_T, B_T, C_T) of docs/models.md#position-model (ψ = 0).

    Args:
        params: the vehicle (mass m [kg] and gravity g [m/s²] are used).
    """
    g, m = params.gravity_mps2, params.mass_kg
    if not (m > 0 and g > 0):
        raise ConfigError("params", f"expected positive mass and gravity, got m = {m} kg, g = {g} m/s^2")
    acc = np.array([[0.0, g, 0.0], [-g, 0.0, 0.0], [0.0, 0.0, 1.0 / m]])
    A, B, C = _double_integrator(acc)
    return LinearModel(A, B, C, None, POSITION_STATES, POSITION_INPUTS, POSITION_OUTPUTS)


def with_acceleration_disturbance(model: LinearModel) -> LinearModel:
    """A continuous double-integrator model augmented with a constant acceleration disturbance.

    State (x, y, z, ẋ, ẏ, ż, d_x, d_y, d_z): ξ̈ = B_acc·u + d, ḋ = 0 — the disturbance model of
    offset-free MPC (an estimated d enters the prediction; the inputs and outputs are unchanged).
    """
    if model.dt_s is not None or model.n_states != 6:
        raise ConfigError("model", "expected the continuous 6-state position model")
    A = np.zeros((9, 9))
    A[:6, :6] = model.A
    A[3:6, 6:9] = np.eye(3)
    B = np.vstack([model.B, np.zeros((3, model.n_inputs))])
    C = np.hstack([model.C, np.zeros((model.n_outputs, 3))])
    states = tuple(model.states) + ("d_x [m/s^2]", "d_y [m/s^2]", "d_z [m/s^2]") if model.states else ()
    return LinearModel(A, B, C, None, states, model.inputs, model.outputs)


def hover_model(params: VehicleParams) -> LinearModel:
    """The whole vehicle about hover: position and attitude models composed (12 states).

    State (x, y, z, φ, θ, ψ, ẋ, ẏ, ż, φ̇, θ̇, ψ̇) — MuJoCo's tangent-space order for a free joint
    at hover (position, rotation vector, linear velocity, body angular velocity, which equal
    the Euler angles and their rates to first order); input (δf [N], τ̃φ, τ̃θ, τ̃ψ [rad/s²]).
    The tilt inputs (φ, θ) of B_T become state couplings: rows ẍ, ÿ of A hold the columns
    of B_T that multiply φ and θ.
    """
    T = position_model(params)
    R = attitude_model(params)
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    pos, ang, vel, rate = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
    A[pos, vel] = T.A[:3, 3:]
    A[ang, rate] = R.A[:3, 3:]
    A[vel, 3:5] = T.B[3:, 0:2]  # tilt (φ, θ) → horizontal acceleration
    B[vel, 0] = T.B[3:, 2]  # δf → vertical acceleration
    B[rate, 1:4] = R.B[3:, :]  # τ̃ → angular acceleration
    C = np.zeros((6, 12))
    C[:, :6] = np.eye(6)
    states = POSITION_STATES[:3] + ATTITUDE_STATES[:3] + POSITION_STATES[3:] + ATTITUDE_STATES[3:]
    return LinearModel(A, B, C, None, states, (POSITION_INPUTS[2],) + ATTITUDE_INPUTS, states[:6])


def attitude_model_discrete(params: VehicleParams, dt_s: float) -> LinearModel:
    """(A_R, B_R) discretised by zero-order hold at ``dt_s`` [s]."""
    return attitude_model(params).discretise(dt_s)


def position_model_discrete(params: VehicleParams, dt_s: float) -> LinearModel:
    """(A_T, B_T) discretised by zero-order hold at ``dt_s`` [s]."""
    return position_model(params).discretise(dt_s)
