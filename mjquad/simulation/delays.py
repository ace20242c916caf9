"""Control and sensor latency in the simulation loop (the model: :mod:`mjquad.scenario.timing`).

Only a flight whose scenario has a ``[timing]`` table goes through here: :func:`step_physics_delayed`
replaces step 5 of a tick (:func:`mjquad.simulation.tick.step_physics`) and
:meth:`Delays.delayed_state` gives the state a controller sees. Without it nothing of this runs
and a flight is bit for bit what it was.

The rotors' controls go through a delay line at the physics rate: ``computed[n]`` is what the
controllers gave for step n (the held controls of their last tick, or their inner loop's), each
vehicle's part arriving at step n + d (d of the tick that computed it); at step n each vehicle's
rotors get the newest part that has arrived, the hover controls of the start before the first.
``Log.ctrl`` records what the rotors got; ``Log.thrust`` and ``Log.command`` what each tick computed.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjquad.dynamics.plant import STATE_ROW_SIZE, VehicleState, body_torques, euler_rates, quat_to_euler, read_state_into
from mjquad.errors import one_line
from mjquad.scenario.timing import Timing, latency_steps

__all__ = ["Delays", "step_physics_delayed"]


class Delays:
    """The delay line and the state history of one flight (made at reset).

    Args:
        timing: the scenario's ``[timing]``.
        physics_dt_s: Δt [s].
        n_ticks, substeps: K ticks of S physics steps.
        ctrl_cols: per vehicle, the indices of its actuators' controls.
        ctrl0: the controls at reset (the hover of the start), what the rotors get before the
            first command arrives.
        qpos0, qvel0: the state at reset (what a sensor latency shows before t = 0).
    """

    def __init__(self, timing: Timing, physics_dt_s: float, n_ticks: int, substeps: int, *, ctrl_cols: list,
                 ctrl0: np.ndarray, qpos0: np.ndarray, qvel0: np.ndarray):
        self.timing = timing
        self.physics_dt_s = physics_dt_s
        self.measured = timing.measured
        #: the fixed control delay [physics steps] (None: measured per tick)
        self.fixed_steps = None if self.measured else latency_steps(float(timing.control_latency_s), physics_dt_s)
        #: the sensor delay [physics steps]
        self.sensor_steps = latency_steps(float(timing.sensor_latency_s), physics_dt_s)
        V, N = len(ctrl_cols), n_ticks * substeps
        self.cols = [np.asarray(c, dtype=int) for c in ctrl_cols]
        self.ctrl0 = np.array(ctrl0, dtype=float)
        self.computed = np.zeros((N, len(self.ctrl0)))
        self.arrive = np.zeros((N, V), dtype=np.int64)
        #: the control delay applied to each tick's commands [physics steps] (K, V)
        self.tick_steps = np.zeros((n_ticks, V), dtype=np.int64)
        self.latest = [-1] * V  # per vehicle, the step whose controls its rotors get now (-1: ctrl0)
        self.qpos0, self.qvel0 = np.array(qpos0, dtype=float), np.array(qvel0, dtype=float)
        self.qvel_log = np.zeros((N, len(self.qvel0))) if self.sensor_steps else None
        self._row = np.empty(STATE_ROW_SIZE)

    def tick_delays(self, k: int, compute_time_s: np.ndarray) -> list[int]:
        """The delay [physics steps] of each vehicle's commands of tick k: the fixed one, or
        ⌈c/Δt⌉ of its controller's measured compute time c [s] (0 for a command given to ``step``).
        """
        if self.measured:
            d = [latency_steps(float(c), self.physics_dt_s) for c in compute_time_s]
        else:
            d = [self.fixed_steps] * len(self.latest)
        self.tick_steps[k] = d
        return d

    def applied(self, n: int, ctrl: np.ndarray) -> None:
        """Write into ``ctrl`` what each vehicle's rotors get at step n (the newest arrived part)."""
        arrive = self.arrive
        for i, cols in enumerate(self.cols):
            best = self.latest[i]
            for m in range(best + 1, n + 1):
                if arrive[m, i] <= n:
                    best = m
            self.latest[i] = best
            ctrl[cols] = self.computed[best, cols] if best >= 0 else self.ctrl0[cols]

    def delayed_state(self, sim, i: int) -> VehicleState:
        """Vehicle i's true state ``sensor_steps`` physics steps before the current tick (the start's
        before t = 0): what its controller sees (noise is added by the caller).
        """
        m = sim.n - self.sensor_steps  # steps done at that instant
        if m <= 0:
            ql, vl = self.qpos0.tolist(), self.qvel0.tolist()
        else:
            ql, vl = sim._qpos_log[m - 1].tolist(), self.qvel_log[m - 1].tolist()
        h = sim.world.handles[i]
        p = sim.world.vehicles[i]
        return read_state_into(ql, vl, h.qpos_adr, h.qvel_adr, np.empty(STATE_ROW_SIZE), p.com_m if any(p.com_m) else None)

    def stats(self, n_ticks_done: int) -> dict:
        """For metrics.json: what was applied (``timing``)."""
        t = self.timing
        steps = self.tick_steps[:n_ticks_done]
        dt = self.physics_dt_s
        out = {
            "control_latency": "measured" if self.measured else ("fixed" if self.fixed_steps else "none"),
            "control_latency_s": t.control_latency_s,
            "sensor_latency_s": t.sensor_latency_s,
            "sensor_delay_steps": self.sensor_steps,
            "sensor_delay_s": self.sensor_steps * dt,
            "bit_reproducible": not self.measured,
        }
        if self.measured:
            flat = steps.ravel().astype(float) * dt
            out["note"] = ("each command was applied after its controller's measured compute time, rounded up to "
                           "physics steps: this flight depends on the machine and its load and is not bit-reproducible")
            if flat.size:
                out["control_delay_s"] = {"mean": float(flat.mean()), "p50": float(np.percentile(flat, 50)),
                                          "p95": float(np.percentile(flat, 95)), "max": float(flat.max())}
        else:
            out["control_delay_steps"] = self.fixed_steps
            out["control_delay_s"] = self.fixed_steps * dt
        return out


def step_physics_delayed(sim, inner: list) -> None:
    """Step 5 of a tick with a control latency (:func:`mjquad.simulation.tick.step_physics`, and the
    delay line of :class:`Delays` between the controllers and the rotors).
    """
    (m, d, V, S, vadr, qpos_v, qvel_v, ctrl_v, xfrc_v, wind_on, wind, drag, frame_ids, thr, qpos_log, ctrl_log, sat_log,
     contacts, active_pairs) = sim._hot_physics
    dl: Delays = sim._delays
    k, n = sim.k, sim.n
    delays = dl.tick_delays(k, sim._compute_time[k])
    step = mujoco.mj_step
    after_step = sim.after_step
    for j in range(S):
        if inner:
            ql = qpos_v.tolist()
            vl = qvel_v.tolist()
            for i, q0, w0, inner_fn, inertia_i, mix_i, a, _four in inner:
                phi, theta, psi = quat_to_euler(ql[q0], ql[q0 + 1], ql[q0 + 2], ql[q0 + 3])
                p_, q_, r_ = vl[w0], vl[w0 + 1], vl[w0 + 2]
                dphi, dtheta, dpsi = euler_rates(phi, theta, p_, q_, r_)
                try:
                    u, aphi, atheta, apsi = inner_fn(phi, theta, psi, dphi, dtheta, dpsi)
                except (Exception, SystemExit) as e:  # as in step_physics: the flight's log is kept
                    sim.inner_failed(i, n, f"inner raised {type(e).__name__}: {one_line(str(e))}")
                    return
                tphi, ttheta, tpsi = body_torques(inertia_i, p_, q_, r_, aphi, atheta, apsi)
                *fs, sat = mix_i(u, tpsi, ttheta, tphi)
                ctrl_v[a] = fs
                if j == 0:
                    thr[k, i, : len(fs)] = fs
                if sat:
                    sat_log[n, i] = True
        held = ctrl_v.copy()  # what the controllers give for this step
        dl.computed[n] = held
        for i in range(V):
            dl.arrive[n, i] = n + delays[i]
        dl.applied(n, ctrl_v)
        ctrl_log[n] = ctrl_v
        if wind_on:
            wk = wind[k]
            for i in range(V):
                b0 = vadr[i]
                xfrc_v[frame_ids[i], 0:3] = -drag[i] * (qvel_v[b0 : b0 + 3] - wk)
        step(m, d)
        ctrl_v[:] = held  # the held controls stay the controllers' (the next step starts from them)
        qpos_log[n] = qpos_v
        if dl.qvel_log is not None:
            dl.qvel_log[n] = qvel_v
        if d.ncon:
            sim._contacts(d, sim._geom_vehicle, active_pairs, contacts)
        elif active_pairs:
            active_pairs.clear()
        if after_step is not None:
            after_step(d, n)
        n += 1
    sim.k, sim.n = k + 1, n

