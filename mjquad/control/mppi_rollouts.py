"""The rollout back-ends of ``mppi`` and ``predictive-sampling`` (:mod:`mjquad.control.mppi`, whose
docstring states the method): the rate loop inside every rollout and the input bounds derived from
the vehicle (:class:`RateLoop`), the shared nonlinear model batched over the samples in numpy
(:class:`NumpyRollout`), and the composed MuJoCo scene through ``mujoco.rollout`` with distance
sensors (:class:`MujocoRollout`). Each returns the samples' trajectories and clearances
(:class:`Rollouts`); the cost is the planner's.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from mjquad.control.base import ControllerContext
from mjquad.control.threads import available_cores
from mjquad.dynamics.envelope import angular_authority
from mjquad.dynamics.rigid_body import RigidBodyModel, state_from_mujoco
from mjquad.errors import ConfigError
from mjquad.scenario.geometry import signed_distance_m

__all__ = ["MIN_THRUST_FRACTION", "MIN_COS_TILT", "RateLoop", "Rollouts", "NumpyRollout", "MujocoRollout", "hull_reach"]

#: The smallest thrust u_z sampled, as a fraction of hover [-]: 0.3 g of downward
#: acceleration at most, so a sample never asks the rotors to idle (a vehicle that drops is
#: slow to catch).
MIN_THRUST_FRACTION = 0.3
#: The smallest cos(tilt) the thrust is compensated for [-] (60°): beyond, the vertical component
#: asked is not held (the rotors' sum bounds it anyway).
MIN_COS_TILT = 0.5


@dataclasses.dataclass(frozen=True)
class RateLoop:
    """The rate loop inside the rollout and the input bounds, derived from the vehicle.

    Attributes:
        gain_per_s: K_ω [1/s].
        rate_max_radps: (3,) bounds of ω_c on body x, y, z [rad/s].
        thrust_min_n, thrust_max_n: the bounds of the thrust's vertical component u_z [N].
        hover_n: the hover thrust m g [N].
        inertia_kgm2: I (3, 3).
        mixer: A⁺ (n_u, 4), body wrench (u, τx, τy, τz) → actuator controls.
        low, high: (n_u,) the actuators' ctrlrange.
    """

    gain_per_s: float
    rate_max_radps: np.ndarray
    thrust_min_n: float
    thrust_max_n: float
    hover_n: float
    inertia_kgm2: np.ndarray
    mixer: np.ndarray
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def of(cls, p: Any, model: RigidBodyModel, vp) -> "RateLoop":
        a = angular_authority(vp)
        k = 1.0 / p.rate_time_constant_s
        rate_max = np.array([a["roll"], a["pitch"], a["yaw"]]) * p.rate_authority_fraction / k
        body = model.body_wrench_matrix  # (u, τx, τy, τz) per actuator
        hover = model.mass_kg * model.gravity_mps2
        return cls(k, rate_max, MIN_THRUST_FRACTION * hover, float(body[0] @ model.input_high), hover,
                   np.asarray(model.inertia_kgm2, dtype=float), np.linalg.pinv(body), model.input_low, model.input_high)

    def controls(self, s: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Actuator controls (n_u, N) at states s (13, N) for commands c (4, N) = (u_z, ω_c), clipped
        to the ctrlrange (module docstring).
        """
        om = s[10:13]
        acc = self.gain_per_s * (c[1:4] - om)
        h = self.inertia_kgm2 @ om
        tau = self.inertia_kgm2 @ acc + np.stack([om[1] * h[2] - om[2] * h[1], om[2] * h[0] - om[0] * h[2], om[0] * h[1] - om[1] * h[0]])
        cos_tilt = np.maximum(1.0 - 2.0 * (s[7] * s[7] + s[8] * s[8]), MIN_COS_TILT)
        w = np.concatenate([(c[0] / cos_tilt)[None], tau], axis=0)
        return np.clip(self.mixer @ w, self.low[:, None], self.high[:, None])


class Rollouts(NamedTuple):
    """What a back-end returns for N sampled command sequences.

    Attributes:
        states: (K + 1, 13, N) p, v, q, ω (the COM; w-first quaternion) at each step.
        clearance_m: (K, N) the smallest signed distance from the hull to any obstacle or other
            vehicle over each step [m] (+inf with none).
    """

    states: np.ndarray
    clearance_m: np.ndarray


def hull_reach(q: np.ndarray, radius_m: float, half_height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(horizontal reach, vertical reach) of the hull from its centre [m] at quaternions q (4, ...)."""
    cos_t = np.clip(1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2), -1.0, 1.0)
    sin_t = np.sqrt(1.0 - cos_t * cos_t)
    return radius_m + half_height_m * sin_t, half_height_m * np.abs(cos_t) + radius_m * sin_t


class NumpyRollout:
    """The ``numpy`` back-end: the shared nonlinear model, batched (module docstring)."""

    def __init__(self, model: RigidBodyModel, loop: RateLoop, ctx: ControllerContext, dt_s: float, cutoff_m: float):
        self.model, self.loop, self.dt_s, self.cutoff_m = model, loop, dt_s, cutoff_m
        self.radius_m, self.half_height_m = ctx.params.radius_m, ctx.params.half_height_m
        self.obstacles = tuple(ctx.obstacles)
        self.scene = ctx.scene

    def others(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """(position, velocity, hull radius) of every other vehicle at the tick (from the scene)."""
        sc = self.scene
        if sc is None:
            return []
        out = []
        for i, (h, p) in enumerate(zip(sc.world.handles, sc.world.vehicles)):
            if i != sc.index:
                out.append((np.array(sc.data.qpos[h.qpos_adr:h.qpos_adr + 3]), np.array(sc.data.qvel[h.qvel_adr:h.qvel_adr + 3]),
                            float(p.radius_m)))
        return out

    def rollout(self, x0: np.ndarray, commands: np.ndarray) -> Rollouts:
        """Roll out commands (N, K, 4) from the state x0 (13,)."""
        cmd = np.ascontiguousarray(commands.transpose(1, 2, 0))  # (K, 4, N)
        states, _ = self.model.rollout_closed_loop(x0, lambda k, s: self.loop.controls(s, cmd[k]), n_steps=cmd.shape[0],
                                                    dt_s=self.dt_s)
        return Rollouts(states, self.clearance(states))

    def clearance(self, states: np.ndarray) -> np.ndarray:
        """(K, N) signed hull distance to the obstacles and the other vehicles [m], at most the
        cutoff (as MuJoCo's distance sensor reports it; +inf with neither).
        """
        p, q = states[1:, 0:3], states[1:, 6:10].transpose(1, 0, 2)
        out = np.full(p.shape[0:1] + p.shape[2:], np.inf)
        others = self.others()
        if not self.obstacles and not others:
            return out
        reach_h, reach_v = hull_reach(q, self.radius_m, self.half_height_m)
        lo, hi = p.min(axis=(0, 2)), p.max(axis=(0, 2))
        pts = np.moveaxis(p, 1, -1)  # (K, N, 3), a view
        for o in self.obstacles:
            far = o.footprint_radius_m + self.radius_m + self.half_height_m + self.cutoff_m
            if (o.center[0] < lo[0] - far or o.center[0] > hi[0] + far or o.center[1] < lo[1] - far or o.center[1] > hi[1] + far):
                continue  # every rollout is beyond the cutoff from it
            np.minimum(out, signed_distance_m(o, pts, grow_h_m=reach_h, grow_v_m=reach_v), out=out)
        t = self.dt_s * np.arange(1, p.shape[0] + 1)
        for c, v, r in others:
            d = np.linalg.norm(p - (c[None, :] + t[:, None] * v[None, :])[:, :, None], axis=1) - r - reach_h
            np.minimum(out, d, out=out)
        return np.minimum(out, self.cutoff_m)


class MujocoRollout:
    """The ``mujoco`` back-end: ``mujoco.rollout`` on a copy of the composed scene with distance
    sensors (module docstring).
    """

    def __init__(self, loop: RateLoop, ctx: ControllerContext, dt_s: float, cutoff_m: float):
        import mujoco
        import mujoco.rollout as mjr  # function-local: the numpy back-end needs neither

        if ctx.scene is None:
            raise ConfigError("mppi.backend", "mujoco needs the simulation's scene in the controller's context; none was given")
        self._mujoco, self._mjr = mujoco, mjr
        sc = ctx.scene
        world, me = sc.world, sc.world.handles[sc.index]
        spec = mujoco.MjSpec.from_string(world.root.to_xml_string(), assets=world.root.get_assets())
        hull = mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, me.collision_geom_id)
        partners = [mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in world.obstacle_geom_ids]
        partners += [mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, h.collision_geom_id)
                     for i, h in enumerate(world.handles) if i != sc.index]
        for name in partners:
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_GEOMDIST, objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=hull,
                            reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=name, cutoff=cutoff_m)
        m = spec.compile()
        m.body_mass[:] = world.model.body_mass  # the scene's own masses (a scaled vehicle's included)
        m.body_inertia[:] = world.model.body_inertia
        m.opt.timestep = world.model.opt.timestep
        self.model = m
        self.n_sensors = len(partners)
        self.substeps = int(round(dt_s / m.opt.timestep))
        self.live, self.scene_model = sc.data, world.model
        self.ctrl_adr = np.array(me.ctrl_adr)
        self.qpos_adr, self.qvel_adr = me.qpos_adr, me.qvel_adr
        self.com_m = np.array(ctx.params.com_m, dtype=float)
        self.loop, self.dt_s = loop, dt_s
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._data: list = []
        self._runner = None

    def _ensure(self):
        """The persistent pool, one thread and one MjData per core (made on first use)."""
        if self._runner is None:
            n = available_cores()
            self._data = [self._mujoco.MjData(self.model) for _ in range(n)]
            self._runner = self._mjr.Rollout(nthread=n)
        return self._runner

    def rollout(self, x0: np.ndarray, commands: np.ndarray) -> Rollouts:
        """Roll out commands (N, K, 4) from the simulation's full physics state at the tick; the
        rate loop reads each sample's own rolled-out rates (its first step: the measured x0).
        """
        mj = self._mujoco
        n, K = commands.shape[0], commands.shape[1]
        s0 = np.empty(mj.mj_stateSize(self.scene_model, self._spec))
        mj.mj_getState(self.scene_model, self.live, s0, self._spec)
        state = np.repeat(s0[None], n, axis=0)
        ctrl = np.repeat(np.array(self.live.ctrl)[None, None], n, axis=0)  # (N, 1, nu): held over the period
        runner = self._ensure()
        states = np.empty((K + 1, 13, n))
        states[0] = np.asarray(x0, dtype=float)[:, None]
        clear = np.full((K, n), np.inf)
        qa, va = 1 + self.qpos_adr, 1 + self.model.nq + self.qvel_adr  # the state's layout: time, qpos, qvel, …
        for k in range(K):
            ctrl[:, 0, self.ctrl_adr] = self.loop.controls(states[k], commands[:, k, :].T).T
            out, sens = runner.rollout(self.model, self._data, state, ctrl, nstep=self.substeps)
            state = out[:, -1, :]
            states[k + 1] = state_from_mujoco(state[:, qa:qa + 7], state[:, va:va + 6], self.com_m).T
            if self.n_sensors:
                clear[k] = sens.min(axis=(1, 2))
        return Rollouts(states, clear)

    def close(self) -> None:
        """Stop the thread pool."""
        if self._runner is not None:
            self._runner.close()
            self._runner = None
