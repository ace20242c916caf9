"""The nonlinear rigid-body model (:mod:`mjquad.dynamics.rigid_body`), batched: one RK4 step, a
sampling MPC's rollout and the tangent Jacobians, for N samples of one vehicle.

**Rows.** ``RigidBodyModel.step`` of N states and inputs (one RK4 step at 0.02 s, inputs
clipped); ``rollout`` of :data:`HORIZON` steps (what a sampling MPC computes per tick); and
``jacobians`` (A 12 × 12 and B 12 × m per sample, what a real-time-iteration NMPC needs per
tick, for N = its horizon). States: random attitudes and rates (|ω| ≈ 2 rad/s), hover thrusts
±30 %. Time: ``time.perf_counter``, the median of :data:`REPEATS` runs of a loop, BLAS
single-threaded; numpy only (no compilation). Run: ``.venv/bin/python bench/run_all.py bench_rigid_body``.
"""

from __future__ import annotations

import time

import numpy as np

from mjquad.control.threads import single_threaded_blas
from mjquad.dynamics.rigid_body import MAX_STEP_S, OMEGA, QUAT, STATE_SIZE, RigidBodyModel
from mjquad.model.world import build_world
from mjquad.scenario.vehicles import BUILTIN

#: Samples per batch, the rollout's steps, runs per row (median) and calls per run.
SIZES = (1, 100, 1000)
HORIZON = 50
REPEATS = 5
CALLS = 20
#: Spread of the random rates [rad/s] and of the inputs around hover [1].
RATE_STD_RADPS = 2.0
INPUT_SPREAD = 0.3


def _batch(model: RigidBodyModel, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x = np.zeros((n, STATE_SIZE))
    x[:, 0:6] = rng.normal(size=(n, 6))
    q = rng.normal(size=(n, 4))
    x[:, QUAT] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, OMEGA] = RATE_STD_RADPS * rng.normal(size=(n, 3))
    u = model.clip(model.hover_input() * (1.0 + INPUT_SPREAD * rng.normal(size=(n, model.input_size))))
    return x, u


def _median_ms(fn) -> float:
    fn()
    runs = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        for _ in range(CALLS):
            fn()
        runs.append((time.perf_counter() - t) / CALLS)
    return 1e3 * float(np.median(runs))


def run() -> str:
    rows = []
    rng = np.random.default_rng(0)
    with single_threaded_blas():
        for name in ("ardrone", "heavy-x"):
            w = build_world(["uav1"], [(0.0, 0.0, 1.0)], vehicle_files=[BUILTIN[name].path], vehicle_labels=[name])
            model = RigidBodyModel.from_vehicle(w.vehicles[0])
            for n in SIZES:
                x, u = _batch(model, n, rng)
                seq = np.broadcast_to(u, (HORIZON, n, model.input_size))
                step = _median_ms(lambda m=model, x=x, u=u: m.step(x, u, MAX_STEP_S))
                roll = _median_ms(lambda m=model, x=x, seq=seq: m.rollout(x, seq, MAX_STEP_S))
                jac = _median_ms(lambda m=model, x=x, u=u: m.jacobians(x, u, MAX_STEP_S))
                rows.append(f"| `{name}` | {n} | {step:.3f} | {roll:.2f} | {jac:.3f} |")
    return "\n".join([
        "## Nonlinear rigid-body model, batched (`bench_rigid_body`)",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_rigid_body`. One RK4 step at 0.02 s of N samples, "
        f"a rollout of {HORIZON} steps, and the tangent Jacobians (A, B) of one step, numpy, BLAS single-threaded; "
        f"median of {REPEATS} runs. `ardrone` has a diagonal inertia tensor (the fast path), `heavy-x` a full one.",
        "",
        f"| vehicle | N | step [ms] | rollout of {HORIZON} [ms] | Jacobians [ms] |",
        "|---|---:|---:|---:|---:|",
        *rows,
    ])
