"""Real-time factor of the simulation loop, against the targets below.

Real-time factor = simulated seconds per wall second of ``Simulator.run`` (state read-out,
controllers, mixer, recording; no video). Baselines in the same run: MuJoCo alone stepping the
same hovering vehicle from a Python loop, and with ``mj_step(nstep=...)`` in C; and MuJoCo alone
on the formation's own three-vehicle scene, which the formation's target is stated against.
Median of REPEATS runs.

For the formation with ``mpc`` on all three vehicles the section also gives where the flight's
wall time goes (:func:`_formation_profile`), so a target that is not met says what remains.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import mujoco

import mjquad  # noqa: F401
from mjquad import control
from mjquad.dynamics.hover import hover_state
from mjquad.flight import runner
from mjquad.model.world import build_world
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare
from mjquad.simulation.simulator import Simulator

REPEATS = 5
TARGET_RTF = 200.0  # PD square, whole loop: at least 200× real time
TARGET_FORMATION_MPC_RTF = 100.0  # formation with MPC on all three vehicles: at least 100×
#: ... and at least this fraction of MuJoCo alone's real-time factor on the same scene, in the same run
TARGET_FORMATION_FRACTION_OF_MUJOCO = 0.25
#: physics steps of the MuJoCo-alone baselines
BASELINE_STEPS = 25000


def _python_loop(w, starts, steps: int = BASELINE_STEPS) -> float:
    """Real-time factor of ``mj_step`` called from a Python loop on world ``w``, every vehicle
    hovering (no controller, no recording) from ``starts``."""
    m, d = w.model, mujoco.MjData(w.model)
    hover_state(w, d, starts)
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return steps * m.opt.timestep / (time.perf_counter() - t)


def _mujoco_alone(steps: int = BASELINE_STEPS) -> tuple[float, float]:
    w = build_world(["uav1"], [(0.0, 0.0, 1.0)])
    m, d = w.model, mujoco.MjData(w.model)
    py = _python_loop(w, [(0.0, 0.0, 1.0)], steps)
    hover_state(w, d, [(0.0, 0.0, 1.0)])
    t = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    c = steps * m.opt.timestep / (time.perf_counter() - t)
    return py, c


def _flight(scenario: str, ctrl: str, vehicle: str | None = None, **kw) -> float:
    vals = []
    s = scenarios.load_scenario(scenario)
    if vehicle is not None:
        s = dataclasses.replace(s, vehicles=tuple(dataclasses.replace(v, vehicle=vehicle) for v in s.vehicles))
    for _ in range(REPEATS):
        prep = prepare(s, ctrl)
        if kw:
            prep.controllers = [control.make(ctrl, **kw) for _ in prep.controllers]
        log, sim = runner.simulate(prep, progress=False)
        vals.append(len(log.qpos) * log.physics_dt_s / sim.wall_time_s)
    return statistics.median(vals)


def _timed(fn, acc: list):
    """``fn`` wrapped so that its wall time is added to ``acc[0]`` [s]."""
    perf = time.perf_counter

    def wrapper(*a):
        t = perf()
        try:
            return fn(*a)
        finally:
            acc[0] += perf() - t

    return wrapper


def _formation_profile(mujoco_rtf: float) -> list[tuple[str, float]]:
    """Where one formation/``mpc`` flight's wall time goes: (stage, seconds), the stages adding up
    to the flight's wall time.

    Measured directly, not by a profiler (which inflates Python calls several times): the
    controllers' ``compute`` from the simulator's own per-tick timer; the plan log (every
    controller's ``plan()`` each tick, which the followers' references read too) and the state
    read-out (``_observe``: states, divergence checks, references) by timers wrapped around
    them; MuJoCo's share as the flight's physics steps at the speed ``mujoco_rtf`` measured on the
    same scene. The rest is the physics-rate path in Python: per vehicle and physics step the
    attitude from the quaternion, the inner loop, the torques, the mixer and the recording.
    """
    prep = prepare(scenarios.load_scenario("formation"), "mpc")
    sim = Simulator.from_prepared(prep, progress=False)
    sim.reset()
    plan_s, observe_s = [0.0], [0.0]
    for c in prep.controllers:
        c.plan = _timed(c.plan, plan_s)
    sim._observe = _timed(sim._observe, observe_s)
    sim.fly()
    wall = sim.wall_time_s
    physics = sim.n * sim.physics_dt_s / mujoco_rtf
    compute = float(sim.compute_time_s.sum())
    parts = [
        ("MuJoCo physics (`mj_step`, at the speed of MuJoCo alone on this scene)", physics),
        ("the three MPCs' `compute` at 50 Hz", compute),
        ("plan log (`plan()` of each vehicle each tick; the followers read the leader's)", plan_s[0]),
        ("state read-out, checks and references (`_observe`) at 50 Hz", observe_s[0]),
    ]
    parts.append(("physics-rate path in Python (attitude, inner loop, torques, mixer, recording) and the rest",
                  wall - sum(v for _, v in parts)))
    return parts


def run() -> str:
    py, c = statistics.median_low([_mujoco_alone() for _ in range(3)])
    rows = [
        ("MuJoCo alone, mj_step from a Python loop (hover, 1 vehicle)", py),
        ("MuJoCo alone, mj_step(nstep) in C (hover, 1 vehicle)", c),
    ]
    pd = _flight("square", "pd")
    pd_inner = _flight("square", "pd", attitude_at_physics_rate=True)
    rows += [
        ("`mjquad` loop, square, `pd` (default: law at 50 Hz, held)", pd),
        ("`mjquad` loop, square, `pd` with attitude terms at 500 Hz", pd_inner),
        ("`mjquad` loop, formation (3 vehicles), `pd`", _flight("formation", "pd")),
    ]
    from mjquad.scenario.vehicles import BUILTIN

    for name in BUILTIN:  # the loop per built-in vehicle ("ardrone" uses the closed-form "+" mixer)
        if name != "ardrone":
            rows.append((f"`mjquad` loop, square, `pd`, vehicle `{name}` (general mixer)", _flight("square", "pd", vehicle=name)))
    prep = prepare(scenarios.load_scenario("formation"), "pd")
    fpy = statistics.median([_python_loop(prep.world, [v.start for v in prep.scenario.vehicles]) for _ in range(3)])
    rows.append(("MuJoCo alone, mj_step from a Python loop (hover, the formation's 3-vehicle scene)", fpy))
    fm = profile = None
    if "mpc" in control.names():
        rows.append(("`mjquad` loop, square, `mpc`", _flight("square", "mpc")))
        fm = _flight("formation", "mpc")
        rows.append(("`mjquad` loop, formation (3 vehicles), `mpc` on all", fm))
        profile = _formation_profile(fpy)
    lines = [
        "## Simulation loop: real-time factor (no video)",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_loop`. Simulated seconds per wall second,",
        f"median of {REPEATS} runs; physics 500 Hz, control 50 Hz.",
        "",
        "| what | real-time factor |",
        "|---|---:|",
    ]
    lines += [f"| {a} | {b:.0f}× |" for a, b in rows]
    met = "met" if pd >= TARGET_RTF else "NOT met"
    lines += [
        "",
        f"Target: at least {TARGET_RTF:.0f}× for the whole `mjquad run` loop of the PD square: **{met}** ({pd:.0f}×).",
    ]
    if fm is not None:
        frac = fm / fpy
        lines.append(
            f"Target: at least {TARGET_FORMATION_MPC_RTF:.0f}× for the formation with MPC on all three vehicles: "
            f"**{'met' if fm >= TARGET_FORMATION_MPC_RTF else 'NOT met'}** ({fm:.0f}×); and at least "
            f"{TARGET_FORMATION_FRACTION_OF_MUJOCO:g} of MuJoCo alone on the same scene in this run: "
            f"**{'met' if frac >= TARGET_FORMATION_FRACTION_OF_MUJOCO else 'NOT met'}** ({fm:.0f} / {fpy:.0f} = {frac:.2f})."
        )
    lines += [
        f"On this machine MuJoCo alone, stepped from Python, runs at {py:.0f}× (about 950× was measured on",
        "another machine), so the loop's own overhead is the difference between the first and third rows.",
    ]
    if profile is not None:
        total = sum(v for _, v in profile)
        lines += [
            "",
            f"Where the formation's wall time goes (one flight with `mpc` on all three vehicles, {total:.2f} s for "
            f"{scenarios.load_scenario('formation').duration_s:g} s of flight; see `_formation_profile`):",
            "",
            "| stage | wall s | share |",
            "|---|---:|---:|",
            *[f"| {a} | {b:.3f} | {100 * b / total:.0f} % |" for a, b in profile],
        ]
        steps = round(scenarios.load_scenario("formation").duration_s / prep.world.model.opt.timestep)
        per = [v / steps * 1e6 for _, v in profile]  # µs per physics step
        budget = per[0] / TARGET_FORMATION_FRACTION_OF_MUJOCO
        lines += [
            "",
            f"Per physics step ({steps} of them) that is {sum(per):.1f} µs, of which MuJoCo {per[0]:.1f} µs. The target "
            f"allows {budget:.1f} µs (MuJoCo's time / {TARGET_FORMATION_FRACTION_OF_MUJOCO:g}); the three attitude loops "
            f"at the physics rate (the thesis' cascade) and the recording take {per[4]:.1f} µs, the three MPCs "
            f"{per[1]:.1f} µs amortised over the {round(steps / (prep.scenario.duration_s / prep.scenario.control_dt_s))} "
            f"physics steps of a tick, the plan log {per[2]:.1f} and the read-out {per[3]:.1f}. The physics-rate path is "
            "CPython arithmetic, not calls: the five functions written out as one fused kernel saved 5 % of the "
            "flight when tried on 2026-12-25 (not kept), so the target needs compiled code for that path or the attitude loop at "
            "the control rate, which would change the thesis' flights.",
        ]
    return "\n".join(lines)
