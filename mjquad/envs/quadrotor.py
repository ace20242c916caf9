"""Gymnasium environments on mjquad's step API (:class:`mjquad.simulation.simulation.Simulation`).

See :class:`QuadrotorEnv` for the spaces, the reward and the episode's end, and
``docs/gymnasium.md`` for the same as a user's page.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from mjquad import control, video
from mjquad.control import policy_io
from mjquad.control.base import Command, Controller, ControllerContext
from mjquad.control.policy_io import ACTIONS, MAX_RATE_RADPS, PREVIEW_S, RATE_TIME_CONSTANT_S, ActionMap, RateLoop
from mjquad.control.threads import single_threaded_blas
from mjquad.dynamics.plant import body_torques
from mjquad.errors import ConfigError
from mjquad.scenario import Scenario, VehicleSpec
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import make_references, prepare
from mjquad.simulation.simulation import Simulation
from mjquad.simulation.status import Status

__all__ = [
    "ACTIONS",
    "PREVIEW_S",
    "ERROR_SCALE_M",
    "CRASH_PENALTY",
    "MAX_RATE_RADPS",
    "RATE_TIME_CONSTANT_S",
    "HOVER_TARGET_M",
    "HOVER_DURATION_S",
    "HOVER_START_OFFSET_M",
    "RENDER_SIZE",
    "hover_scenario",
    "attitude_authority",
    "RateLoop",
    "QuadrotorEnv",
    "HoverEnv",
    "TrackEnv",
    "ControllerPolicy",
]

# ACTIONS (the constructor's ``action``), PREVIEW_S (the observation's preview [s]) and the rate
# loop's MAX_RATE_RADPS and RATE_TIME_CONSTANT_S are defined once, with the observation and the
# action maps, below the environments (mjquad.control.policy_io, which the ``policy`` controller
# shares), and re-exported here.

#: Reward: exp(−|p − r| / ERROR_SCALE_M) per step [m]; a step that ends the episode by a
#: crash (collision, left the arena, divergence) gets −CRASH_PENALTY instead [-].
ERROR_SCALE_M = 0.5
CRASH_PENALTY = 10.0
#: Hover-v0: the target [m], episode length [s], and the box around the target the start is
#: drawn from, uniformly, per axis [m].
HOVER_TARGET_M = (0.0, 0.0, 1.0)
HOVER_DURATION_S = 10.0
HOVER_START_OFFSET_M = 0.5
#: Rendered frame size (width, height) [px] (even: the video module's requirement).
RENDER_SIZE = (320, 240)


def hover_scenario(duration_s: float = HOVER_DURATION_S) -> Scenario:
    """The Hover-v0 task as a scenario: one vehicle, its one waypoint the target."""
    v = VehicleSpec("uav1", HOVER_TARGET_M, (HOVER_TARGET_M,), dwell_s=duration_s)
    return Scenario(name="hover", duration_s=duration_s, vehicles=(v,))


def attitude_authority(sim: Simulation, i: int) -> np.ndarray:
    """Largest angular accelerations (τ̃φ, τ̃θ, τ̃ψ) [rad/s²] vehicle ``i`` of ``sim`` can command
    about each body axis alone at hover thrust (:func:`mjquad.control.policy_io.attitude_authority`).
    """
    return policy_io.attitude_authority(sim.world.vehicles[i])


def _box(b: policy_io.SpaceBounds) -> spaces.Box:
    return spaces.Box(b.low, b.high, b.shape, np.float64)


class QuadrotorEnv(gymnasium.Env):
    """One vehicle of an mjquad scenario as a Gymnasium environment (``mjquad/Hover-v0``,
    ``mjquad/Track-v0``); the scenario's other vehicles fly with their own controllers.

    Args:
        scenario: a built-in scenario's name, a scenario file, or a :class:`~mjquad.scenario.Scenario`
            (Hover-v0: its own one-vehicle hover at (0, 0, 1) m; Track-v0: ``square``).
        vehicle: a built-in vehicle's name or an MJCF file, for every vehicle (default: the scenario's).
        action: ``"rotor_thrusts"``, ``"thrust_rates"`` or ``"thrust_accels"`` (the table below).
        agent: the index of the vehicle the actions fly (default 0).
        duration_s: episode length [s] (default: the scenario's).
        control_dt_s: period of one ``step`` [s] (default: the scenario's; a whole multiple of
            the physics step).
        start_offset_m: the agent's start is drawn uniformly within ± this per axis around the
            scenario's start at each reset [m] (Hover-v0: 0.5; Track-v0: 0).
        render_mode: None or ``"rgb_array"`` (mjquad's renderer, headless EGL).
        render_size: (width, height) [px] of a rendered frame.

    Observation (``Box(-inf, inf, (15,), float64)``), from the agent's *measured* state (the
    scenario's sensor noise, if any): position error, velocity, Euler angles, body rates and the
    reference's preview, defined once in :mod:`mjquad.control.policy_io` (its table), which the
    ``policy`` controller shares.

    Action (``Box(-1, 1, (n,), float64)``), held over the step's physics steps:

    =================  ====  =====================================================================
    action             n     meaning of a = −1 … 1
    =================  ====  =====================================================================
    ``rotor_thrusts``  m     each actuator's control across its ``ctrlrange`` (rotor thrust [N])
    ``thrust_rates``   4     u = (a₀+1)/2·u_max [N]; ω_d = a₁…₃·π rad/s, tracked at the physics rate
                             by τ̃ = (ω_d − ω)/0.05 s (torque gain I/τ_r per axis)
    ``thrust_accels``  4     u = (a₀+1)/2·u_max [N]; τ̃ = a₁…₃·τ̃_max [rad/s²] about body x, y, z
                             (mjquad's ``Command``), τ̃_max the vehicle's authority at hover
    =================  ====  =====================================================================

    u_max is the vehicle's largest collective thrust (thrust-to-weight × m g). The observation
    and the action maps are :mod:`mjquad.control.policy_io`'s, which the ``policy`` controller
    flies a trained policy with.

    Reward: exp(−|p − r(t)| / 0.5 m) ∈ (0, 1] per step, after the step; −10 on a step that
    crashes. **Terminated**: the agent's vehicle (or any other) touched the floor, an obstacle
    or another vehicle, left the arena, or the simulation diverged (a MuJoCo warning, a
    non-finite state) or another vehicle's controller failed. **Truncated**: the episode
    reached ``duration_s``. ``info``: ``t`` [s], ``status``, ``error_m`` [m].
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        scenario: Any = "square",
        vehicle: str | None = None,
        action: str = "thrust_accels",
        agent: int = 0,
        duration_s: float | None = None,
        control_dt_s: float | None = None,
        start_offset_m: float = 0.0,
        render_mode: str | None = None,
        render_size: tuple[int, int] = RENDER_SIZE,
    ):
        if action not in ACTIONS:
            raise ConfigError("action", f"expected one of {list(ACTIONS)}, got {action!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("render_mode", f"expected None or 'rgb_array', got {render_mode!r}")
        s = scenario if isinstance(scenario, Scenario) else scenarios.load_scenario(str(scenario))
        self.scenario_control_dt_s = s.control_dt_s  #: the scenario's own control period [s]
        if vehicle is not None:
            s = dataclasses.replace(s, vehicles=tuple(dataclasses.replace(v, vehicle=vehicle) for v in s.vehicles))
        over = {k: float(v) for k, v in (("duration_s", duration_s), ("control_dt_s", control_dt_s)) if v is not None}
        if over:
            s = dataclasses.replace(s, **over)
        if not 0 <= int(agent) < len(s.vehicles):
            raise ConfigError("agent", f"expected a vehicle index 0…{len(s.vehicles) - 1}, got {agent!r}")
        self.agent = int(agent)
        self.action_kind = action
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.start_offset_m = float(start_offset_m)
        prep = prepare(s, None, 0)
        # the agent's slot: the rate loop (used by thrust_rates; the other actions command the
        # vehicle at every step, which bypasses it); references that preview the agent's plan
        # (formation followers) see none
        prep.controllers[self.agent] = RateLoop()
        prep.references = make_references(s, prep.controllers)
        self.scenario = s
        self.sim = Simulation.from_prepared(prep)
        self.metadata = {**self.metadata, "render_fps": 1.0 / s.control_dt_s}
        i = self.agent
        p = self.sim.world.vehicles[i]
        self.params = p
        #: the action's map to a command, shared with the ``policy`` controller
        self.action_map = am = ActionMap(action, p)
        self._lo, self._hi = am.lo, am.hi
        self.max_thrust_n = am.max_thrust_n  #: u_max [N]
        self.max_accel_radps2 = am.max_accel_radps2  #: τ̃_max per body axis [rad/s²]
        self.action_space = _box(am.bounds())
        self.observation_space = _box(policy_io.observation_bounds())
        self._start = tuple(s.vehicles[i].start)
        self._renderer = None
        self._render_data = None
        self._n_contacts = 0

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        sim_seed = int(rng.integers(2**31 - 1))
        starts = [tuple(v.start) for v in self.scenario.vehicles]
        if self.start_offset_m > 0.0:
            off = rng.uniform(-self.start_offset_m, self.start_offset_m, 3)
            starts[self.agent] = tuple(float(c) for c in np.asarray(self._start) + off)
        self.sim.reset(seed=sim_seed, starts=starts)
        self._n_contacts = 0
        return self._obs(), self._info()

    def step(self, action):
        a = self.action_map.check(action)
        cmds: list = [None] * len(self.sim.names)
        kind = self.action_kind
        cmds[self.agent] = self.action_map.command(a, self.sim.controllers[self.agent])
        status = self.sim.step(None if kind == "thrust_rates" else cmds)
        crashed = status in (Status.LEFT_ARENA, Status.DIVERGED, Status.CONTROLLER_FAILED) or len(self.sim.contacts) > self._n_contacts
        self._n_contacts = len(self.sim.contacts)
        obs = self._obs()
        truncated = status is Status.COMPLETED and not crashed
        reward = -CRASH_PENALTY if crashed else math.exp(-float(np.linalg.norm(obs[0:3])) / ERROR_SCALE_M)
        return obs, reward, bool(crashed), bool(truncated), self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None

        if self._renderer is None:
            model = video.look_model(self.sim.model, self.render_size)
            import mujoco

            self._render_model = model
            self._render_data = mujoco.MjData(model)
            self._renderer = video.FrameRenderer(model, self.render_size, chase=f"{self.sim.names[self.agent]}/chase")
        video.replay_state(self._render_model, self._render_data, self.sim.data.qpos)
        return self._renderer.render(self._render_data, text=f"t = {self.sim.t:.2f} s")

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ helpers
    def _obs(self) -> np.ndarray:
        sim, i = self.sim, self.agent
        return policy_io.observation(sim.measured_state(i), self._ref_now(), sim.references[i].position(sim.t + PREVIEW_S))

    def _ref_now(self) -> np.ndarray:
        """r(t) of the agent (the reference is not updated at a tick that stopped the flight)."""
        sim, i = self.sim, self.agent
        if sim.status in (Status.LEFT_ARENA, Status.DIVERGED):
            return np.asarray(sim.references[i].position(sim.t), dtype=float)
        return sim.reference_position(i)

    def _info(self) -> dict[str, Any]:
        sim, i = self.sim, self.agent
        err = float(np.linalg.norm(sim.state(i).pos - self._ref_now()))
        return {"t": sim.t, "status": sim.status.value, "error_m": err}

    def action_for(self, cmd: Command) -> np.ndarray:
        """The action (in this env's space) that applies ``cmd`` = (u [N], τ̃ [rad/s²]) for this
        step: the inverse of the ``thrust_accels`` map, or for ``rotor_thrusts`` the mixer's
        thrusts for it (torques from the agent's current body rates), clipped to [−1, 1].
        """
        kind = self.action_kind
        if kind == "thrust_accels":
            m = self.max_accel_radps2
            a = np.array([2.0 * cmd[0] / self.max_thrust_n - 1.0, cmd[1] / m[0], cmd[2] / m[1], cmd[3] / m[2]])
        elif kind == "rotor_thrusts":

            w = self.sim.state(self.agent).omega
            tphi, ttheta, tpsi = body_torques(self.params.inertia_for_plant, w[0], w[1], w[2], cmd[1], cmd[2], cmd[3])
            *f, _ = self.sim.mixers[self.agent].mix(cmd[0], tphi, ttheta, tpsi)
            a = 2.0 * (np.asarray(f) - self._lo) / (self._hi - self._lo) - 1.0
        else:
            raise ConfigError("action", "a Command maps to 'thrust_accels' or 'rotor_thrusts' actions, not 'thrust_rates'")
        return np.clip(a, -1.0, 1.0)


class HoverEnv(QuadrotorEnv):
    """``mjquad/Hover-v0``: hold (0, 0, 1) m from a start drawn within ±0.5 m per axis, 10 s
    (see :class:`QuadrotorEnv` for the spaces, reward and end).
    """

    def __init__(self, scenario: Any = None, start_offset_m: float = HOVER_START_OFFSET_M, **kw: Any):
        super().__init__(hover_scenario() if scenario is None else scenario, start_offset_m=start_offset_m, **kw)


class TrackEnv(QuadrotorEnv):
    """``mjquad/Track-v0``: follow a scenario's waypoint schedule (default ``square``; any
    built-in scenario or file; see :class:`QuadrotorEnv`).
    """


class ControllerPolicy:
    """A controller plugin as an environment's policy, flying it as ``mjquad run`` does.

    Args:
        env: a :class:`QuadrotorEnv` (or a wrapper of one) with ``thrust_accels`` or
            ``rotor_thrusts`` actions.
        controller: a registered controller's name, or a :class:`~mjquad.control.base.Controller`.
        control_dt_s: the controller's period [s] (default: the scenario's own); a whole
            multiple of the env's step.
        **options: the controller's constructor options (with a name).

    Call :meth:`reset` after each ``env.reset``, then ``action = policy(obs)``. ``compute`` sees
    the agent's measured state and its reference at the controller's period, as in
    ``mjquad run``; a controller with an inner loop (``mpc``) runs it at every step of an env
    stepped at the physics rate (``control_dt_s=`` the physics step in ``gymnasium.make``),
    on the true attitude, as ``mjquad run``'s loop does.
    """

    def __init__(self, env: gymnasium.Env, controller: str | Controller, control_dt_s: float | None = None, **options: Any):
        self.env = env.unwrapped
        self.controller = control.make(controller, **options) if isinstance(controller, str) else controller
        sim = self.env.sim
        self.dt = float(control_dt_s or self.env.scenario_control_dt_s)
        ratio = self.dt / sim.control_dt_s
        self.every = round(ratio)
        if self.every < 1 or abs(ratio - self.every) > 1e-9:
            raise ConfigError("control_dt_s", f"expected a whole multiple of the env's step {sim.control_dt_s} s, got {self.dt} s")
        if self.controller.inner_loop and sim.control_dt_s != sim.physics_dt_s:
            raise ConfigError("control_dt_s", f"{self.controller.name or type(self.controller).__name__} has an inner loop at the "
                                              f"physics rate: make the env with control_dt_s={sim.physics_dt_s} (its physics step)")

    def reset(self, seed: int | None = None) -> None:
        """Bind the controller to the agent's vehicle (the env's seed unless ``seed``)."""
        sim, i = self.env.sim, self.env.agent
        ctx = ControllerContext(sim.world.vehicles[i], self.dt, sim.physics_dt_s, sim.world.obstacles,
                                np.random.default_rng(sim.seed if seed is None else seed))
        with single_threaded_blas(self.controller.uses_blas):  # as the simulator resets its own
            self.controller.reset(ctx)
        self._calls = 0
        self._held: Command | None = None

    def __call__(self, obs=None) -> np.ndarray:
        sim, i = self.env.sim, self.env.agent
        c = self.controller
        if self._calls % self.every == 0:
            with single_threaded_blas(c.uses_blas):
                out = c.compute(sim.t, sim.measured_state(i), sim.references[i])
            if out is not None:
                self._held = Command(*out)
        self._calls += 1
        if c.inner_loop:
            s = sim.state(i)
            e, r = s.euler, s.euler_rates
            cmd = c.inner(float(e[0]), float(e[1]), float(e[2]), float(r[0]), float(r[1]), float(r[2]))
        else:
            cmd = self._held
        return self.env.action_for(cmd)
