"""Test-only policies ``obs -> action`` for the ``policy`` controller (tests/test_policy.py), loaded
with ``--plugin tests/policy_plugin.py`` and named ``policy_plugin:<attr>``.

``hover_gain`` is a linear state feedback a = b + K·obs written in the environments' observation
(mjquad.control.policy_io) and ``thrust_accels`` action, designed by hand as an LQR would give it
on the hover-linearised model (a cascade read as one gain matrix), for the built-in ``ardrone``:

- altitude: z̈ = −k_pz e_z − k_dz v_z with ω_z = 2 rad/s, ζ = 1 (k_pz = 4, k_dz = 4), through
  u = m (g + z̈), i.e. a₀ = a₀_hover + 2 m z̈ / u_max;
- horizontal: the tilt set-points θ_d = −(k_p e_x + k_d v_x)/g, φ_d = +(k_p e_y + k_d v_y)/g
  (ẍ = g θ, ÿ = −g φ at hover, yaw 0) with ω_p = 1.5 rad/s, ζ = 0.8, tracked by
  τ̃ = −k_a (η − η_d) − d_a ω with ω_a = 8 rad/s, ζ = 0.7 (k_a = 64, d_a = 11), and yaw
  τ̃ψ = −16 ψ − 8 r; each τ̃ over the env's τ̃_max of its axis.

The vehicle's constants (m, u_max, τ̃_max) are read once from the env's own action map of the
built-in vehicle, as a trained policy has them baked into its weights.
"""

import numpy as np
from gymnasium import spaces

from mjquad.control.policy_io import OBSERVATION_SIZE, ActionMap
from mjquad.model.world import build_scenario_world
from mjquad.scenario import Scenario, VehicleSpec

G = 9.81
OMEGA_Z, ZETA_Z = 2.0, 1.0
OMEGA_P, ZETA_P = 1.5, 0.8
K_ATT, D_ATT = 64.0, 11.0
K_YAW, D_YAW = 16.0, 8.0


def _vehicle():
    s = Scenario(name="policy-plugin", duration_s=1.0, vehicles=(VehicleSpec("uav1", (0.0, 0.0, 1.0), ((0.0, 0.0, 1.0),), dwell_s=1.0),))
    return build_scenario_world(s).vehicles[0]


class LinearPolicy:
    """a = b + K·obs (not clipped: the controller and the env clip alike)."""

    def __init__(self, K: np.ndarray, b: np.ndarray):
        self.K, self.b = K, b

    def __call__(self, obs):
        return self.b + self.K @ obs


def _hover_gain() -> LinearPolicy:
    p = _vehicle()
    am = ActionMap("thrust_accels", p)
    m_phi, m_theta, m_psi = am.max_accel_radps2
    K = np.zeros((4, OBSERVATION_SIZE))
    b = np.zeros(4)
    b[0] = 2.0 * p.hover_thrust_n / am.max_thrust_n - 1.0
    zscale = 2.0 * p.mass_kg / am.max_thrust_n
    K[0, 2], K[0, 5] = -zscale * OMEGA_Z**2, -zscale * 2.0 * ZETA_Z * OMEGA_Z
    kp, kd = OMEGA_P**2, 2.0 * ZETA_P * OMEGA_P
    # τ̃φ = −K_ATT (φ − φ_d) − D_ATT p, φ_d = (kp e_y + kd v_y)/g
    K[1, 6], K[1, 9], K[1, 1], K[1, 4] = -K_ATT, -D_ATT, K_ATT * kp / G, K_ATT * kd / G
    # τ̃θ = −K_ATT (θ − θ_d) − D_ATT q, θ_d = −(kp e_x + kd v_x)/g
    K[2, 7], K[2, 10], K[2, 0], K[2, 3] = -K_ATT, -D_ATT, -K_ATT * kp / G, -K_ATT * kd / G
    K[3, 8], K[3, 11] = -K_YAW, -D_YAW
    K[1] /= m_phi
    K[2] /= m_theta
    K[3] /= m_psi
    return LinearPolicy(K, b)


hover_gain = _hover_gain()


class Recording(LinearPolicy):
    """hover_gain, keeping every observation it was called on (``seen``)."""

    def __init__(self, base: LinearPolicy):
        super().__init__(base.K, base.b)
        self.seen: list[np.ndarray] = []

    def __call__(self, obs):
        self.seen.append(np.array(obs))
        return super().__call__(obs)


#: hover_gain with a record of what it saw (the test compares it with the env's observations)
recorded_gain = Recording(hover_gain)


def wobble(obs):
    """Four numbers that depend on every part of the observation, for any 4-wide action space:
    not a controller, a probe of the maps (near the hover thrust, small rotations: a short
    flight stays in the air).
    """
    x = np.tanh(obs[[2, 0, 1, 8]] + 0.1 * obs[[5, 9, 10, 11]] + 0.01 * obs[12:15].sum())
    return np.array([0.05, 0.0, 0.0, 0.0]) + np.array([-0.2, 0.02, 0.02, 0.02]) * x


def wrong_shape(obs):
    """Three numbers where thrust_accels takes four."""
    return np.zeros(3)


def nan_when_moving(obs):
    """hover_gain's action, until the vehicle moves faster than 0.2 m/s: then NaN."""
    a = hover_gain(obs)
    if np.linalg.norm(obs[3:6]) > 0.2:
        a[1] = np.nan
    return a


class Declared(LinearPolicy):
    """hover_gain declaring its spaces, as an SB3 model does (float32 boxes, as SB3 keeps them)."""

    def __init__(self, base: LinearPolicy, n_action: int):
        super().__init__(base.K, base.b)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (n_action,), np.float32)


#: declares the env's spaces for thrust_accels (4 actions): accepted
declared_ok = Declared(hover_gain, 4)
#: declares 3 actions: refused for thrust_accels
declared_three = Declared(hover_gain, 3)
