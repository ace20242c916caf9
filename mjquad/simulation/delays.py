"""Control and sensor latency in the simulation loop (the model: :mod:`mjquad.scenario.timing`).

Only a flight whose scenario has a ``[timing]`` table goes through here: step 5 of a tick
(:func:`mjquad.simulation.tick.step_physics`) routes the controls through :meth:`Delays.route`
before each physics step, and :meth:`Delays.delayed_state` gives the state a controller sees.
Without it nothing of this runs and a flight is bit for bit what it was.

The rotors' controls go through a delay line at the physics rate: ``computed[n]`` is what the
controllers gave for step n (the held controls of their last tick, or their inner loop's), each
vehicle's part arriving at step n + d (d of the tick that computed it); at step n each vehicle's
rotors get the newest part that has arrived, the hover controls of the start before the first.
``Log.ctrl`` records what the rotors got; ``Log.thrust`` and ``Log.command`` what each tick computed.
"""

from __future__ import annotations

import numpy as np

from mjquad.dynamics.plant import STATE_ROW_SIZE, VehicleState, read_state_into
from mjquad.scenario.timing import Timing, latency_steps

__all__ = ["Delays"]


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

    def tick_delays(self, k: int, compute_time_s: np.ndarray) -> np.ndarray:
        """The delay [physics steps] of each vehicle's commands of tick k: the fixed one, or
        ⌈c/Δt⌉ of its controller's measured compute time c [s] (0 for a command given to ``step``).
        """
        if self.measured:
            d = [latency_steps(float(c), self.physics_dt_s) for c in compute_time_s]
        else:
            d = [self.fixed_steps] * len(self.latest)
        self.tick_steps[k] = d
        return self.tick_steps[k]

    def route(self, n: int, ctrl: np.ndarray, delays: np.ndarray) -> np.ndarray:
        """Step n of the delay line: record what the controllers give (``ctrl``), each vehicle's
        part arriving ``delays`` steps later, and write into ``ctrl`` what the rotors get now;
        returns the controllers' controls (to restore after the physics step).
        """
        held = ctrl.copy()
        self.computed[n] = held
        self.arrive[n] = n + delays
        self.applied(n, ctrl)
        return held

    def record(self, n: int, qvel: np.ndarray) -> None:
        """After physics step n: keep the velocities a sensor latency reads back."""
        if self.qvel_log is not None:
            self.qvel_log[n] = qvel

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
