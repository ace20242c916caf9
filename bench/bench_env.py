"""Control steps per second of the step API and of the Gymnasium environments (no rendering).

One ardrone hovering at (0, 0, 1) m, 50 Hz control, 500 Hz physics (10 physics steps per
control step). Rows, each the median of REPEATS runs of STEPS control steps:

- MuJoCo alone: ``mujoco.mj_step`` ten times per control step from a Python loop (the physics
  every row below also does);
- a loop hand-built from mjquad's pieces (state read-out, torques, mixer, ``mj_step``), no log;
- a user loop around :meth:`mjquad.simulation.simulation.Simulation.step` with a held ``Command`` (hover thrust),
  and with the scenario's ``pd`` controller;
- ``env.step`` of ``mjquad/Hover-v0`` per action space.
"""

from __future__ import annotations

import statistics
import time

import gymnasium
import mujoco
import numpy as np

import mjquad.envs  # noqa: F401  (registers the ids)
from mjquad.control.base import Command
from mjquad.dynamics.hover import hover_state
from mjquad.dynamics.mixer import make_mixer
from mjquad.dynamics.plant import STATE_ROW_SIZE, body_torques, read_state_into
from mjquad.envs import ACTIONS
from mjquad.envs.quadrotor import hover_scenario
from mjquad.simulation.prepare import prepare
from mjquad.simulation.simulation import Simulation

REPEATS = 5
STEPS = 2000  # control steps per run (40 s of flight)
TARGET_STEPS_PER_S = 10_000  # the step API's user loop at 50 Hz control / 500 Hz physics


def _median_rate(fn) -> float:
    return statistics.median(fn() for _ in range(REPEATS))


def _sim() -> Simulation:
    return Simulation.from_prepared(prepare(hover_scenario(STEPS * 0.02 + 1.0), "pd", 0))


def _mujoco_alone(sim: Simulation) -> float:
    m, d = sim.model, mujoco.MjData(sim.model)
    hover_state(sim.world, d, sim.starts)
    t = time.perf_counter()
    for _ in range(STEPS):
        for _ in range(sim.substeps):
            mujoco.mj_step(m, d)
    return STEPS / (time.perf_counter() - t)


def _hand_built(sim: Simulation) -> float:
    m, d = sim.model, mujoco.MjData(sim.model)
    hover_state(sim.world, d, sim.starts)
    h, p = sim.world.handles[0], sim.world.vehicles[0]
    mix = make_mixer(p).mix
    row = np.zeros(STATE_ROW_SIZE)
    a = list(h.ctrl_adr)
    u = p.hover_thrust_n
    t = time.perf_counter()
    for _ in range(STEPS):
        s = read_state_into(d.qpos.tolist(), d.qvel.tolist(), h.qpos_adr, h.qvel_adr, row)
        w = s.omega
        tphi, ttheta, tpsi = body_torques(p.inertia_for_plant, w[0], w[1], w[2], 0.0, 0.0, 0.0)
        *f, _ = mix(u, tphi, ttheta, tpsi)
        d.ctrl[a] = f
        for _ in range(sim.substeps):
            mujoco.mj_step(m, d)
    return STEPS / (time.perf_counter() - t)


def _step_api(sim: Simulation, commanded: bool) -> float:
    sim.reset()
    cmd = [Command(sim.world.vehicles[0].hover_thrust_n, 0.0, 0.0, 0.0)] if commanded else None
    step = sim.step
    t = time.perf_counter()
    for _ in range(STEPS):
        step(cmd)
    return STEPS / (time.perf_counter() - t)


def _env(action: str) -> float:
    env = gymnasium.make("mjquad/Hover-v0", action=action, duration_s=STEPS * 0.02 + 1.0, start_offset_m=0.0)
    u = env.unwrapped
    if action == "rotor_thrusts":
        a = 2.0 * (u.params.hover_thrust_n / len(u._lo) - u._lo) / (u._hi - u._lo) - 1.0
    else:
        a = np.zeros(4)
        a[0] = 2.0 * u.params.hover_thrust_n / u.max_thrust_n - 1.0
    env.reset(seed=0)
    step = env.step
    t = time.perf_counter()
    for _ in range(STEPS):
        step(a)
    rate = STEPS / (time.perf_counter() - t)
    env.close()
    return rate


def run() -> str:
    sim = _sim()
    rows = [
        ("MuJoCo alone: 10 × `mj_step` per control step, Python loop", _median_rate(lambda: _mujoco_alone(sim))),
        ("hand-built loop from mjquad's pieces (state, torques, mixer, 10 × `mj_step`; no log, no checks)", _median_rate(lambda: _hand_built(sim))),
    ]
    api = _median_rate(lambda: _step_api(sim, True))
    rows += [
        ("`Simulation.step([Command])`: user loop, held hover command (log, checks)", api),
        ("`Simulation.step()`: the scenario's `pd`", _median_rate(lambda: _step_api(sim, False))),
    ]
    for a in ACTIONS:
        rows.append((f"`env.step` of `mjquad/Hover-v0`, `action=\"{a}\"`", _median_rate(lambda a=a: _env(a))))
    base = rows[0][1]
    lines = [
        "## Step API and Gymnasium environments: control steps per second (no rendering)",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_env`. One vehicle hovering, 50 Hz control,",
        f"500 Hz physics (10 physics steps per control step); median of {REPEATS} runs of {STEPS} steps.",
        "",
        "| what | control steps/s | vs MuJoCo alone |",
        "|---|---:|---:|",
    ]
    lines += [f"| {w} | {r:,.0f} | {r / base:.2f} |" for w, r in rows]
    met = "met" if api >= TARGET_STEPS_PER_S else "NOT met"
    target = f"Target: at least {TARGET_STEPS_PER_S:,} control steps/s for the user loop around the step API: **{met}** ({api:,.0f}/s)."
    lines += ["", target]
    return "\n".join(lines)
