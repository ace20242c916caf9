"""The position MPC's parameters (:class:`MPCParams`, horizons in seconds and weights of a cost
integrated over time), its inner attitude loop's gains, and the horizons in steps at a rate.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjquad.control.params import check_knobs, knob
from mjquad.control.pd import PDGains
from mjquad.control.qp import QP_SOLVERS, SolverSettings
from mjquad.errors import ConfigError

__all__ = [
    "MPC_ATTITUDE_GAINS",
    "MIN_FEEDBACK_FRACTION",
    "MPCParams",
    "horizon_steps",
]


#: Inner attitude loop of the MPC: ω_a = √400 = 20 rad/s, ζ = 28/(2·20) = 0.7. The position
#: model (A_T, B_T) treats the tilt command as the tilt; the residual lag of the attitude loop
#: (≈ 2ζ/ω_a = 0.07 s) must be small against the position loop. With the PD's own attitude gains
#: (ω_a = 8 rad/s, lag 0.17 s) a linear analysis of the MPC's closed loop gives 35% instead of
#: 9% overshoot on a step. The bounds keep b_p + b_d = 70 rad/s² inside the roll/pitch
#: authority at hover, 2·(f_max − m·g/4)·l/I_xx ≈ 78 rad/s² for the AR.Drone-like vehicle.
MPC_ATTITUDE_GAINS = PDGains(kp_att=400.0, kd_att=28.0, b_p_att=40.0, b_d_att=30.0)


#: Share of the tilt and thrust-change range kept for the feedback when a trajectory's
#: feed-forward is on [-]: a trajectory that asks for more than 70% of the 10° tilt limit gets
#: its feed-forward clipped there, so the MPC still has 3° (0.5 m/s² of correction) to reject
#: errors with; the total stays within the limit either way.
MIN_FEEDBACK_FRACTION = 0.3


@dataclasses.dataclass(frozen=True)
class MPCParams:
    """Parameters of the position MPC (units in brackets).

    Horizons are in seconds and the weights are those of a cost integrated over time, so a change
    of the control period T changes how finely the controller samples the same problem, not the
    problem (:meth:`steps`, :meth:`step_weights`): Hp = round(horizon_s / T), Hu = round(control_horizon_s
    / T) (at least 1), and with e the tracking error and u̇ ≈ Δu/T the input's rate,
    Σ q_step e² + r_step Δu² ≈ ∫ (q e² + r u̇²) dt for q_step = q·T and r_step = r/T. At the default
    T = 0.02 s these are exactly the thesis' per-step values (Hp = 100, Hu = 5, q = 1 and 4, r = 1600
    and 0.5).

    Attributes:
        horizon_s: prediction horizon Hp·T [s]. 2 s: the horizon must cover the braking
            from the speeds the tilt limit allows: a 4 m leg at a = g·tan 10° = 1.7 m/s²
            reaches about 2.6 m/s, which takes 1.5 s to brake. With a 1 s preview
            the MPC sees the need to brake too late and overshoots the square's corners by
            about 1 m; with 2 s by about 0.2 m. Hp costs little: the QP's size is set by Hu.
        control_horizon_s: control horizon Hu·T [s] (Δu(k+i|k) = 0 for i ≥ Hu). 0.1 s: the first
            move hardly changes with more moves, and the QP has 3·Hu variables.
        hw: first costed prediction step Hw [steps]; 1 (the default) costs from the first
            predicted step, at any rate.
        q_xy: tracking weight on x and y [1/(m² s)] (50: 1 per step at 50 Hz).
        q_z: tracking weight on z [1/(m² s)] (200: 4 per step at 50 Hz).
        r_tilt: weight on the rate of φ_d and θ_d [s/rad²] (32: 1600 per step at 50 Hz). It sets
            how gently the tilt changes: the default makes the square's legs smooth (0.2 m
            overshoot) while the tilt still reaches its limit at the start of each leg; a
            sixteenth of it overshoots by 0.5 m.
        r_thrust: weight on the rate of δf [s/N²] (0.01: 0.5 per step at 50 Hz).
        angle_limit_deg: range limit on φ_d and θ_d [deg], 10° as the thesis' angles on the
            square (about ±10°); the obstacle flight uses 6°.
        thrust_delta_fraction: range limit |δf| ≤ this × m·g [-]; 0.5 keeps the total thrust
            within the rotors' 4·f_max ≈ 1.9·m·g with room for the attitude torques.
        tilt_slew_degps: slew limit on φ_d and θ_d [deg/s]; None: no slew constraint.
        thrust_slew_n_s: slew limit on δf [N/s]; None: no slew constraint.
        safe_brake_time_s: time constant [s] of the braking hover used as the last fallback.
        attitude: gains of the inner attitude loop (only the attitude and yaw terms of the
            :class:`PDGains` are used); default :data:`MPC_ATTITUDE_GAINS`.
        solver: QP solver settings and the acceptance test (:class:`SolverSettings`).
        qp_solver: ``daqp`` or ``osqp`` for the constrained steps, replacing ``solver.qp_solver``
            (a parameter a scenario or ``--param`` can set; None keeps the settings' own).
        disturbance_gain: λ of the disturbance observer [-], in [0, 1). 0 (the default) is the
            thesis' MPC, with no disturbance model. λ > 0 makes the MPC offset-free: the model is
            augmented with a constant acceleration disturbance d (world frame, m/s²), estimated
            each tick from the velocity innovation, d̂ ← d̂ + λ·(v_k − v̂_k)/T, where v̂_k is the
            velocity one period after tick k−1 predicted with the *measured* attitude at both
            ends (so the attitude loop's lag is not mistaken for a disturbance) and d̂. The
            estimate converges as (1 − λ)^k; wind, drag and a mass mismatch are what it absorbs.
        feed_forward: use a smooth trajectory's acceleration as a known input over the horizon
            (see the module docstring); False: its position preview only, for comparison.
    """

    horizon_s: float = knob(2.0, "s", "(0, 10]", doc="prediction horizon Hp·T")
    control_horizon_s: float = knob(0.1, "s", "(0, 10]", doc="control horizon Hu·T, at most horizon_s")
    hw: int = knob(1, "steps", "[1, inf)", doc="first costed prediction step Hw")
    q_xy: float = knob(50.0, "1/(m² s)", "(0, inf)", doc="tracking weight on x and y")
    q_z: float = knob(200.0, "1/(m² s)", "(0, inf)", doc="tracking weight on z")
    r_tilt: float = knob(32.0, "s/rad²", "[0, inf)", doc="weight on the rate of φ_d and θ_d")
    r_thrust: float = knob(0.01, "s/N²", "[0, inf)", doc="weight on the rate of δf")
    angle_limit_deg: float = knob(10.0, "deg", "(0, 45)", doc="range limit on φ_d and θ_d")
    thrust_delta_fraction: float = knob(0.5, "-", "(0, 1)", doc="range limit |δf| ≤ this × m·g")
    tilt_slew_degps: float | None = knob(None, "deg/s", "(0, inf)", doc="slew limit on φ_d and θ_d (none: no limit)")
    thrust_slew_n_s: float | None = knob(None, "N/s", "(0, inf)", doc="slew limit on δf (none: no limit)")
    safe_brake_time_s: float = knob(1.0, "s", "(0, inf)", doc="time constant of the braking hover (last fallback)")
    attitude: PDGains = MPC_ATTITUDE_GAINS
    solver: SolverSettings = dataclasses.field(default_factory=SolverSettings)
    disturbance_gain: float = knob(0.0, "-", "[0, 1)", doc="λ of the disturbance observer (0: off)")
    feed_forward: bool = knob(True, "-", None,
                              doc="follow a trajectory's own input (its acceleration as tilt and thrust) and decide only the deviation")
    qp_solver: str | None = knob(None, "-", None, doc="QP solver of the constrained steps, daqp or osqp (none: the solver settings', daqp)")

    def __post_init__(self) -> None:
        check_knobs(self, "mpc")  # each parameter against its declared kind and bounds
        if self.qp_solver is not None and self.qp_solver not in QP_SOLVERS:
            raise ConfigError("mpc.qp_solver", f"expected one of {', '.join(QP_SOLVERS)}, got {self.qp_solver!r}")
        if self.control_horizon_s > self.horizon_s:
            raise ConfigError("mpc.control_horizon_s", f"the control horizon ({self.control_horizon_s} s) must not exceed "
                                                       f"the prediction horizon ({self.horizon_s} s)")
        if not isinstance(self.attitude, PDGains):
            raise ConfigError("mpc.attitude", f"expected PDGains, got {type(self.attitude).__name__}")
        if not isinstance(self.solver, SolverSettings):
            raise ConfigError("mpc.solver", f"expected SolverSettings, got {type(self.solver).__name__}")

    def steps(self, dt_s: float) -> tuple[int, int]:
        """(Hp, Hu) [steps] at control period ``dt_s`` [s] (see the class docstring)."""
        hp, hu = horizon_steps(self.horizon_s, self.control_horizon_s, dt_s)
        if self.hw > hp:
            raise ConfigError("mpc.hw", f"Hw = {self.hw} must not exceed Hp = {hp} (horizon_s = {self.horizon_s} s at T = {dt_s} s)")
        return hp, hu

    def step_weights(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(Q, R) per step at control period ``dt_s`` [s]: q·T on (x, y, z), r/T on the moves."""
        return (np.array([self.q_xy, self.q_xy, self.q_z]) * dt_s,
                np.array([self.r_tilt, self.r_tilt, self.r_thrust]) / dt_s)

    @property
    def solver_settings(self) -> SolverSettings:
        """``solver`` with ``qp_solver`` applied."""
        if self.qp_solver is None or self.qp_solver == self.solver.qp_solver:
            return self.solver
        return dataclasses.replace(self.solver, qp_solver=self.qp_solver)

    @property
    def angle_limit_rad(self) -> float:
        return math.radians(self.angle_limit_deg)


def horizon_steps(horizon_s: float, control_horizon_s: float, dt_s: float) -> tuple[int, int]:
    """(Hp, Hu) [steps] of horizons [s] at a step ``dt_s`` [s]: Hp = round(horizon_s/dt_s), Hu at
    least control_horizon_s (ceil, less a rounding allowance: 0.1 s / 0.02 s = 5.000000000000001),
    both at least 1 and Hu ≤ Hp.
    """
    hp = max(1, round(horizon_s / dt_s))
    hu = min(hp, max(1, math.ceil(control_horizon_s / dt_s - 1e-9)))
    return hp, hu
