"""Steps 4 and 5 of a control tick of :class:`~mjquad.simulation.simulation.Simulation` (see its
module docstring): the commands, turned into actuator controls once and held for the period, then
the physics steps with the inner loops, drag, contacts and the physics-rate log. Each step reads a
context built at reset (:class:`ComputeContext`, :class:`PhysicsContext`) into locals.
"""

from __future__ import annotations

import math
import signal
import time
from typing import NamedTuple

import mujoco
import numpy as np

from mjquad.control.base import Command
from mjquad.dynamics.plant import body_torques, euler_rates, quat_to_euler
from mjquad.errors import one_line
from mjquad.simulation.events import record_new_contacts
from mjquad.simulation.status import RotorThrusts

__all__ = ["ComputeContext", "PhysicsContext", "plugin_interrupt", "as_command", "as_controls", "compute", "step_physics"]


def plugin_interrupt() -> bool:
    """Whether a KeyboardInterrupt raised here came from a controller, not from the user: this
    process ignores SIGINT (a campaign's worker), so no Ctrl-C can have raised it.
    """
    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def as_command(out) -> "Command | str":
    """A controller's return value that is not a :class:`Command`, as one: any 4 real numbers
    (a tuple, a numpy array); else the one-line reason it is none (a ``str``).
    """
    if not isinstance(out, (str, bytes)):
        try:
            vals = [float(x) for x in out]
        except (TypeError, ValueError):
            vals = None
        if vals is not None and len(vals) == 4:
            return Command(*vals)
    text = one_line(repr(out))
    return (f"{text[:60] + '…' if len(text) > 60 else text} ({type(out).__name__}); "
            "expected a Command (u [N], τ̃φ, τ̃θ, τ̃ψ [rad/s²]) or None")


def as_controls(out: RotorThrusts, m: int) -> "RotorThrusts | str":
    """A controller's :class:`RotorThrusts` as ``m`` float64 controls; else the one-line reason
    it is not that (a ``str``).
    """
    try:
        f = np.asarray(out.controls, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        f = None
    if f is None or len(f) != m or not np.isfinite(f).all():
        text = one_line(repr(out.controls))
        return f"RotorThrusts({text[:60] + '…' if len(text) > 60 else text}); expected {m} finite actuator controls"
    return RotorThrusts(f)


class ComputeContext(NamedTuple):
    """What step 4 of a tick reads (built at reset: per-vehicle lists and persistent views)."""

    n_vehicles: int
    substeps: int
    names: tuple
    ctrl_adr: list
    four_rotors: list
    inertia: list
    mix: list
    controllers: list
    references: list
    ctrl: np.ndarray
    sensed: bool  # the controllers see Simulation.measured_state (noise, sensor latency)
    state_log: np.ndarray
    thrust_log: np.ndarray
    saturated_log: np.ndarray
    plan_log: np.ndarray | None
    plan_idx: list
    compute_time: np.ndarray


class PhysicsContext(NamedTuple):
    """What step 5 of a tick reads (built at reset: the model, data, views and log buffers)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    n_vehicles: int
    substeps: int
    qvel_adr: list
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    ctrl_mv: memoryview  # of ctrl, for stores per actuator
    xfrc_applied: np.ndarray
    wind_on: bool
    wind_mps: np.ndarray
    drag_nspm: list
    frame_ids: list
    thrust_log: np.ndarray
    qpos_log: np.ndarray
    ctrl_log: np.ndarray
    saturated_log: np.ndarray
    contacts: list
    active_pairs: set


def compute(sim, cmds: list | None) -> str:
    """Step 4: each vehicle's command (its controller's, on the measured state, or the one
    given), turned into actuator controls once and held for the period. Returns what a
    failing controller did ("" when none failed).
    """
    (V, S, names, cadr, four, inertia, mix, controllers, references, ctrl_v, sensed, state_log, thr, sat_log,
     plan_log, plan_idx, compute_time) = sim._hot_compute
    k, n = sim.k, sim.n
    t = k * sim.control_dt_s
    states = sim._state_list
    perf = time.perf_counter
    isfinite = math.isfinite
    for i in range(V):
        out = None if cmds is None else cmds[i]
        if out is None:
            c = controllers[i]
            meas = states[i] if not sensed else sim.measured_state(i)
            tc = perf()
            try:
                out = c.compute(t, meas, references[i])
            except (Exception, SystemExit) as e:  # a controller bug (or its sys.exit) must not lose the flight's log
                # one line (the message is printed as one and fills a table cell)
                return f"{names[i]}: compute raised {type(e).__name__}: {one_line(str(e))}"
            except KeyboardInterrupt:
                if not plugin_interrupt():
                    raise  # the user's Ctrl-C: the flight stops as interrupted
                return f"{names[i]}: compute raised KeyboardInterrupt (not a Ctrl-C: this process ignores SIGINT)"
            compute_time[k, i] = perf() - tc
            if out is not None and type(out) is not Command:  # the actuators' controls, or 4 numbers
                out = as_controls(out, len(cadr[i])) if type(out) is RotorThrusts else as_command(out)
                if type(out) is str:
                    return f"{names[i]}: compute returned {out}"
            if plan_log is not None and i in plan_idx:
                p = c.plan()
                if p is not None:
                    h = min(len(p), plan_log.shape[2])
                    plan_log[k, i, :h] = p[:h]
            if out is None:
                if not c.inner_loop:
                    return f"{names[i]}: compute returned None but the controller has no inner loop"
                continue
            if type(out) is Command and not isfinite(out[0] + out[1] + out[2] + out[3]):
                return f"{names[i]}: non-finite command {tuple(out)}"
        if type(out) is RotorThrusts:
            a = cadr[i]
            f = out.controls
            fc = np.clip(f, sim._ctrl_lo[i], sim._ctrl_hi[i])
            ctrl_v[a] = fc
            thr[k, i, : len(a)] = fc
            if (fc != f).any():
                sat_log[n : n + S, i] = True
            continue
        row = state_log[k, i]
        tphi, ttheta, tpsi = body_torques(inertia[i], row[12], row[13], row[14], out[1], out[2], out[3])
        if four[i]:
            f1, f2, f3, f4, sat = mix[i](out[0], tphi, ttheta, tpsi)
            a = cadr[i]
            ctrl_v[a[0]], ctrl_v[a[1]], ctrl_v[a[2]], ctrl_v[a[3]] = f1, f2, f3, f4
            thr[k, i, :4] = (f1, f2, f3, f4)
        else:
            *fs, sat = mix[i](out[0], tphi, ttheta, tpsi)
            ctrl_v[cadr[i]] = fs
            thr[k, i, : len(fs)] = fs
        if sat:
            sat_log[n : n + S, i] = True
    return ""


def step_physics(sim, inner: list) -> None:
    """Step 5: the physics steps of the period, each vehicle's inner loop (``inner``: those
    that run theirs this tick) before every step, wind drag, contacts, the physics-rate log.
    """
    (m, d, V, S, vadr, qpos_v, qvel_v, ctrl_v, ctrl_mv, xfrc_v, wind_on, wind, drag, frame_ids, thr, qpos_log, ctrl_log,
     sat_log, contacts, active_pairs) = sim._hot_physics
    k, n = sim.k, sim.n
    step = mujoco.mj_step
    after_step = sim.after_step
    n0 = n
    # a [timing] control latency: the controls go to the rotors through the delay line
    # (mjquad.simulation.delays); None, and this loop is the plain one
    dl = sim._delays
    if dl is not None:
        delays = dl.tick_delays(k, sim._compute_time[k])
    for j in range(S):
        if inner:
            ql = qpos_v.tolist()
            vl = qvel_v.tolist()
            # the controls are stored through a memoryview of MuJoCo's ctrl: a store per rotor
            # without numpy's indexing (about half the time of a list written back at once)
            for i, q0, w0, inner_fn, inertia_i, mix_i, a, four_i in inner:
                phi, theta, psi = quat_to_euler(ql[q0], ql[q0 + 1], ql[q0 + 2], ql[q0 + 3])
                p_, q_, r_ = vl[w0], vl[w0 + 1], vl[w0 + 2]
                dphi, dtheta, dpsi = euler_rates(phi, theta, p_, q_, r_)
                try:
                    u, aphi, atheta, apsi = inner_fn(phi, theta, psi, dphi, dtheta, dpsi)
                except (Exception, SystemExit) as e:  # a bug in the inner loop must not lose the flight's log
                    sim.inner_failed(i, n, f"inner raised {type(e).__name__}: {one_line(str(e))}")
                    return
                tphi, ttheta, tpsi = body_torques(inertia_i, p_, q_, r_, aphi, atheta, apsi)
                if four_i:
                    f1, f2, f3, f4, sat = mix_i(u, tphi, ttheta, tpsi)
                    ctrl_mv[a[0]], ctrl_mv[a[1]], ctrl_mv[a[2]], ctrl_mv[a[3]] = f1, f2, f3, f4
                    if j == 0:
                        thr[k, i, :4] = (f1, f2, f3, f4)
                else:
                    *fs, sat = mix_i(u, tphi, ttheta, tpsi)
                    for c_, f in zip(a, fs):
                        ctrl_mv[c_] = f
                    if j == 0:
                        thr[k, i, : len(fs)] = fs
                if sat:
                    sat_log[n, i] = True
            ctrl_log[n] = ctrl_v
        if dl is not None:  # what the rotors get now; the controllers' own controls come back after the step
            held = dl.route(n, ctrl_v, delays)
            ctrl_log[n] = ctrl_v
        if wind_on:  # linear drag on the air-relative velocity, at every physics step
            wk = wind[k]
            for i in range(V):
                b0 = vadr[i]
                xfrc_v[frame_ids[i], 0:3] = -drag[i] * (qvel_v[b0 : b0 + 3] - wk)
        step(m, d)
        if dl is not None:
            ctrl_v[:] = held
            dl.record(n, qvel_v)
        qpos_log[n] = qpos_v
        if d.ncon:
            record_new_contacts(m, d, sim._geom_vehicle, active_pairs=active_pairs, out=contacts)
        elif active_pairs:
            active_pairs.clear()
        if after_step is not None:
            after_step(d, n)
        n += 1
    if not inner and dl is None:
        ctrl_log[n0:n] = ctrl_v
    sim.k, sim.n = k + 1, n
