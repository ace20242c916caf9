"""The MPC core's two QP paths (DAQP, OSQP) give the same minimiser as an exact reference, and
every tick's solve is bounded: an overrun goes down the fallback ladder and is counted.

The exact reference is the same optimal-control problem written independently (states by the
model equations, inputs as u(k−1) + Σ Δu) in CVXPY and solved by Clarabel, an interior-point
method, at tolerances of 1e-12: its error is far below the 1e-6 the paths are held to.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import threadpoolctl

from mjquad.control.linear_model import LinearModel
from mjquad.control.mpc import MPCController
from mjquad.control.mpc_core import SOURCE_QP, SOURCE_SAFE, SOURCE_SHIFTED, ExtraSpec, ExtraStep, LinearMPC
from mjquad.control.qp import QP_SOLVERS, SolverSettings
from mjquad.flight import runner
from mjquad.model.vehicle import VehicleParams
from mjquad.model.world import build_world
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare
from mjquad.simulation.simulation import Simulation

_spec = importlib.util.spec_from_file_location("bench_qp", Path(__file__).resolve().parents[1] / "bench" / "bench_qp.py")
bench_qp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_qp)
DT_S, TAU_MAX_NM, TILT_MAX_RAD = bench_qp.DT_S, bench_qp.TAU_MAX_NM, bench_qp.TILT_MAX_RAD

#: First moves agree within this, relative to the input's range (|u_max|): "the same minimiser".
#: DAQP solves the active set's equations exactly (rounding, ~1e-12 of the range); OSQP polished
#: (an exact solve on the active set it found) likewise; Clarabel at 1e-12 gap/feasibility.
FIRST_MOVE_RTOL = 1e-6
#: Settings under which OSQP's answer is the exact minimiser: its ADMM at 1e-9 followed by
#: polishing. (At its default 1e-6 the answer is accurate to ~1e-4 of the range: within the
#: acceptance tolerance, but not the same minimiser to 1e-6.) That takes OSQP longer than the
#: tick's time budget (tens of ms cold), so the budget is off here.
OSQP_EXACT = dict(qp_solver="osqp", eps_abs=1e-9, eps_rel=1e-9, polishing=True, max_iter=100000, budget_fraction=None)



def settings(solver: str, exact: bool = True, **kw) -> SolverSettings:
    """A path's settings: OSQP at :data:`OSQP_EXACT` unless ``exact`` is False (its defaults).

    Without the wall-clock budget unless ``kw`` sets one: these tests are about answers and
    iteration budgets, and a loaded test machine must not turn a cold start into an overrun.
    """
    base = OSQP_EXACT if solver == "osqp" and exact else {"qp_solver": solver, "budget_fraction": None}
    return SolverSettings(**{**base, **kw})


@functools.lru_cache(maxsize=1)
def hover_params() -> VehicleParams:
    """The built-in vehicle's parameters, as the compiled model gives them."""
    return build_world(["uav1"], [(0.0, 0.0, 1.0)], physics_dt_s=0.002).vehicles[0]


def hover_tracking(n_steps: int, solver: str, exact: bool = True, **kw) -> tuple[LinearMPC, LinearModel]:
    """The benchmark's 12-state hover MPC (one definition: ``bench/bench_qp.py``) for a path."""
    return bench_qp.hover_problem(hover_params(), n_steps, settings(solver, exact, **kw))


def exact_first_move(mpc: LinearMPC, x, u, T, extra: ExtraStep | None = None) -> np.ndarray:
    """Δu(k|k) of the same problem from the model equations, by Clarabel (see the module)."""
    import cvxpy as cp

    model, hp, hu, m = mpc.model, mpc.hp, mpc.hu, mpc.m
    dU = cp.Variable((hu, m))
    cons, cost = [], 0
    xk, uk = np.asarray(x, float), np.asarray(u, float)
    for i in range(hp):
        if i < hu:
            uk = uk + dU[i]
            if np.isfinite(mpc.du_max[i]).all():
                cons += [mpc.du_min[i] <= dU[i], dU[i] <= mpc.du_max[i]]
            if np.isfinite(mpc.u_max[i]).all():
                cons += [mpc.u_min[i] <= uk, uk <= mpc.u_max[i]]
        xk = model.A @ xk + model.B @ uk
        if np.isfinite(mpc.y_max[i]).all():
            cons += [mpc.y_min[i] <= mpc.C_con @ xk, mpc.C_con @ xk <= mpc.y_max[i]]
        if i + 1 >= mpc.hw:
            cost += cp.quad_form(model.C @ xk - T[i + 1 - mpc.hw], mpc.Q[i + 1 - mpc.hw])
    for j in range(hu):
        cost += cp.quad_form(dU[j], mpc.R[j])
    if extra is not None:
        s = cp.Variable(mpc.n_s)
        z = cp.hstack([cp.vec(dU, order="C"), s])
        cost += extra.q_du @ cp.vec(dU, order="C") + extra.q_s @ s + cp.sum(cp.multiply(mpc.extra.weight, cp.square(s)))
        E = np.hstack([extra.rows_du, extra.rows_s])
        cons += [E @ z >= extra.lower, s >= mpc.extra.lower]
    cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12,
                                              tol_ktratio=1e-12, max_iter=500)
    return dU.value[0]


def assert_same_first_move(a: np.ndarray, b: np.ndarray, mpc: LinearMPC) -> None:
    scale = np.abs(mpc.u_max[0])
    np.testing.assert_array_less(np.abs(a - b), FIRST_MOVE_RTOL * scale)


# ---------------------------------------------------------------------- same minimiser
@pytest.mark.parametrize("target_m, active", [(1.0, True), (0.002, False)])
def test_each_path_gives_the_exact_first_move_on_the_hover_problem(target_m, active):
    """A step to (1, 1, 1) m saturates torques and tilt; a 2 mm step leaves every row inactive."""
    N = 20
    T = np.zeros((N, 16))
    T[:, :3] = target_m
    x, u = np.zeros(16), np.zeros(4)
    moves = {}
    for solver in QP_SOLVERS:
        mpc, _ = hover_tracking(N, solver, shortcut=False)  # every step through the QP solver
        sol = mpc.solve(x, u, T)
        assert sol.source == SOURCE_QP and sol.status == "solved"
        moves[solver] = sol.du[0]
        z = np.concatenate([sol.du.ravel(), sol.s])
        Az = mpc.A_con @ z
        n_active = int(((Az - mpc._l) < 1e-7).sum() + ((mpc._u - Az) < 1e-7).sum())
        assert (n_active > 0) == active
    ref = exact_first_move(mpc, x, u, T)
    assert_same_first_move(moves["daqp"], ref, mpc)
    assert_same_first_move(moves["osqp"], ref, mpc)
    assert_same_first_move(moves["daqp"], moves["osqp"], mpc)


def test_hot_started_daqp_stays_exact_over_a_closed_loop_step():
    """Each tick starts from the previous tick's active set; every first move is still exact."""
    N = 20
    daqp_mpc, model = hover_tracking(N, "daqp")
    T = np.zeros((N, 16))
    T[:, :3] = 1.0
    x, u = np.zeros(16), np.zeros(4)
    sources = set()
    for k in range(25):
        sol = daqp_mpc.solve(x, u, T)
        sources.add(sol.source)
        assert not sol.fallback
        if k % 6 == 0:  # Clarabel through CVXPY takes about a second: every sixth tick
            assert_same_first_move(sol.u - u, exact_first_move(daqp_mpc, x, u, T), daqp_mpc)
        u = sol.u
        x = model.A @ x + model.B @ u
    assert SOURCE_QP in sources  # the constrained path was exercised, hot-started
    assert daqp_mpc.counts["qp_solves"] >= 10


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_extra_rows_slacks_and_linear_cost_give_the_exact_minimiser(solver):
    """The obstacle MPC's extensions: a softened half-plane Σ Δu − s ≤ hi, slack s ≥ 0, q_du."""
    dt = 0.1
    model = LinearModel([[1.0, dt], [0.0, 1.0]], [[dt * dt / 2], [dt]], [[1.0, 0.0]], dt)
    hu = 5
    spec = ExtraSpec(n_vars=1, weight=np.array([50.0]), lower=np.zeros(1), upper=np.full(1, np.inf),
                     pattern_du=np.ones((1, hu), bool), pattern_s=np.ones((1, 1), bool))
    mpc = LinearMPC(model, 20, hu, 1, Q=1.0, R=0.05, u_min=-1.0, u_max=1.0, extra=spec, settings=settings(solver))
    # −Σ Δu + s ≥ −0.3 (that is Σ Δu − s ≤ 0.3), pulled against by the tracking cost
    e = ExtraStep(q_du=np.full(hu, -0.2), q_s=np.array([0.5]), rows_du=-np.ones((1, hu)), rows_s=np.ones((1, 1)),
                  lower=np.array([-0.3]), upper=None)
    x, u, T = np.zeros(2), np.zeros(1), np.full((20, 1), 3.0)
    sol = mpc.solve(x, u, T, e)
    assert sol.source == SOURCE_QP and sol.s[0] > 1e-3  # the slack is used: the row is soft here
    assert_same_first_move(sol.du[0], exact_first_move(mpc, x, u, T, dataclass_full(e)), mpc)


def dataclass_full(e: ExtraStep) -> ExtraStep:
    return ExtraStep(q_du=e.q_du, q_s=e.q_s, rows_du=e.rows_du, rows_s=e.rows_s, lower=e.lower, upper=e.upper)


def test_a_zero_slack_weight_makes_that_core_use_osqp():
    """DAQP needs a non-singular Hessian; a weightless (boxed) extra variable leaves it singular."""
    model = LinearModel([[1.0]], [[1.0]], [[1.0]], 0.1)
    spec = ExtraSpec(n_vars=1, weight=np.zeros(1), lower=np.zeros(1), upper=np.ones(1),
                     pattern_du=np.ones((1, 2), bool), pattern_s=np.ones((1, 1), bool))
    mpc = LinearMPC(model, 4, 2, 1, Q=1.0, R=0.1, u_min=-1.0, u_max=1.0, extra=spec)
    assert mpc.qp_solver == "osqp" and mpc.stats()["qp_solver"] == "osqp"
    assert LinearMPC(model, 4, 2, 1, Q=1.0, R=0.1, u_min=-1.0, u_max=1.0).qp_solver == "daqp"


# ---------------------------------------------------------------------- bounded ticks
@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_a_forced_overrun_engages_the_fallback_and_is_counted(solver):
    """A budget of one iteration cannot solve the saturated step: the tick falls back."""
    N = 20
    good, model = hover_tracking(N, solver)
    T = np.zeros((N, 16))
    T[:, :3] = 1.0
    x, u = np.zeros(16), np.zeros(4)
    first = good.solve(x, u, T)
    assert first.source == SOURCE_QP
    starved, _ = hover_tracking(N, solver, max_iter=1)
    # the first tick has no plan to shift: the safe input; the next one shifts it
    s1 = starved.solve(x, u, T)
    assert s1.source == SOURCE_SAFE and s1.status == "max_iter_reached"
    st = starved.stats()
    assert st["qp_overruns"] == 1 and st["fallbacks"] == 1 and st["fallback_safe"] == 1
    # with a good plan stored, an overrun shifts it
    starved._plan_du, starved._plan_u_prev, starved._plan_age = first.du.ravel(), u, 0
    x1 = model.A @ x + model.B @ first.u
    s2 = starved.solve(x1, first.u, T)
    assert s2.source == SOURCE_SHIFTED
    # the plan's next input, held in the range (the plan may sit on a bound to within rounding)
    np.testing.assert_allclose(s2.u, np.clip(first.u + first.du[1], starved.u_min[0], starved.u_max[0]), rtol=0, atol=1e-15)
    assert starved.stats()["qp_overruns"] == 2 and starved.stats()["fallback_shifted"] == 1


#: DAQP reads its clock once every this many iterations (DAQP 0.11): a budget shorter than any
#: solve stops a solve that needs more iterations at the first reading, and never one that
#: needs fewer.
DAQP_CLOCK_EVERY = 32


def test_a_solve_past_its_time_budget_is_an_overrun_and_falls_back():
    """A 1 ns budget: the saturated N = 20 step needs more than :data:`DAQP_CLOCK_EVERY`
    iterations from cold, so it stops at the first clock reading; the N = 10 one needs fewer and
    completes. The iteration counts are checked first (without a budget), so the test says so
    if a solver version changes them rather than failing on the status."""
    T20 = np.zeros((20, 16))
    T20[:, :3] = 1.0
    for n, more in ((20, True), (10, False)):
        free, _ = hover_tracking(n, "daqp", shortcut=False)
        it = free.solve(np.zeros(16), np.zeros(4), T20[:n]).iterations
        assert (it > DAQP_CLOCK_EVERY) == more, (n, it)
    mpc, _ = hover_tracking(20, "daqp", time_limit_s=1e-9, shortcut=False)
    sol = mpc.solve(np.zeros(16), np.zeros(4), T20)
    assert sol.status == "time_limit_reached" and sol.fallback
    assert sol.iterations == DAQP_CLOCK_EVERY  # stopped at the first reading of the clock
    assert mpc.stats()["qp_overruns"] == 1 and mpc.stats()["fallbacks"] == 1
    small, _ = hover_tracking(10, "daqp", time_limit_s=1e-9, shortcut=False)
    assert small.solve(np.zeros(16), np.zeros(4), T20[:10]).status == "solved"


def test_the_time_budget_is_a_fraction_of_the_sampling_period():
    s = SolverSettings()
    assert s.time_budget_s(0.02) == pytest.approx(s.budget_fraction * 0.02)
    assert SolverSettings(budget_fraction=None).time_budget_s(0.02) is None
    assert SolverSettings(time_limit_s=1e-3).time_budget_s(0.02) == 1e-3
    mpc, _ = hover_tracking(5, "daqp", budget_fraction=s.budget_fraction)
    assert mpc.stats()["max_qp_time_budget_s"] == pytest.approx(s.budget_fraction * DT_S)
    assert mpc._daqp.model.settings["time_limit"] == pytest.approx(s.budget_fraction * DT_S)


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_every_accepted_tick_of_a_constrained_flight_holds_the_bounds(solver):
    """Closed loop on the linear model from a 1 m step: torques and tilt saturate for many ticks.

    Applied inputs are clipped into their range, so they hold exactly, fallbacks included; the
    planned tilt of every accepted answer holds to the acceptance tolerance (``violation_tol``).
    Each path runs at its default settings without the time budget (this is about bounds, not
    speed). DAQP solves every tick; OSQP may stop at its iteration limit and fall back.
    """
    N = 20
    mpc, model = hover_tracking(N, solver, exact=False)
    T = np.zeros((N, 16))
    T[:, :3] = 1.0
    x, u = np.zeros(16), np.zeros(4)
    tol = mpc.settings.violation_tol
    saturated = 0
    for _ in range(150):
        sol = mpc.solve(x, u, T)
        assert (np.abs(sol.u) <= mpc.u_max[0]).all()
        if solver == "daqp":
            assert not sol.fallback
        if not sol.fallback:
            tilt = mpc.predict(x, u, sol.du)[:, 3:5]
            assert np.abs(tilt).max() <= TILT_MAX_RAD + tol
        saturated += bool((np.abs(sol.u[1:]) >= TAU_MAX_NM * (1 - 1e-9)).any())
        u = sol.u
        x = model.A @ x + model.B @ u
    assert saturated >= 5  # the bounds were really active
    assert mpc.stats()["max_qp_violation"] <= tol
    assert np.abs(x[:3] - 1.0).max() < 0.05  # and the flight got there (3 s of a 1 m step)


# ---------------------------------------------------------------------- threads
def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpoolctl.threadpool_info() if lib["user_api"] == "blas"]


class _ThreadSpy(MPCController):
    """``mpc`` that records the BLAS libraries' thread counts while it builds its matrices
    (reset) and while it computes."""

    def reset(self, ctx):
        self.seen_at_reset = _blas_threads()
        super().reset(ctx)

    def compute(self, t, state, ref):
        if not hasattr(self, "seen"):
            self.seen = _blas_threads()
        return super().compute(t, state, ref)


def test_a_flight_runs_its_controllers_on_single_threaded_blas_and_restores_the_users_setting():
    s = dataclasses.replace(scenarios.load_scenario("square"), duration_s=0.1)
    prep = prepare(s, "mpc")
    spy = _ThreadSpy()
    prep.controllers[0] = spy
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):  # the user's setting
        before = _blas_threads()
        runner.simulate(prep, progress=False)
        after = _blas_threads()
    assert 2 in before  # (a library built single-threaded reports 1 whatever it is told)
    # worker threads woken while the matrices are built would still spin in the first ticks
    assert spy.seen_at_reset == [1] * len(before)
    assert spy.seen == [1] * len(before)
    assert after == before


def _one_tick_under_two_user_threads(name: str, spy) -> tuple[list[int], list[int]]:
    """Reset and step once a 0.1 s square whose controller is ``spy`` (built-in ``name``'s
    subclass) under a user's limit of 2 BLAS threads: the threads before, and after the tick."""
    prep = prepare(dataclasses.replace(scenarios.load_scenario("square"), duration_s=0.1), name)
    prep.controllers[0] = spy
    sim = Simulation.from_prepared(prep)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        sim.reset()
        sim.step()
        return before, _blas_threads()


def test_a_tick_of_the_step_api_computes_on_single_threaded_blas_and_restores_the_users_setting():
    """``Simulation.step`` (a Gymnasium user's loop) as ``fly``: one thread while a controller
    builds its matrices and computes, the user's count again between the ticks."""
    spy = _ThreadSpy()
    before, between = _one_tick_under_two_user_threads("mpc", spy)
    assert 2 in before
    assert spy.seen_at_reset == [1] * len(before) and spy.seen == [1] * len(before)
    assert between == before


def test_a_scalar_law_is_computed_on_the_users_threads():
    """A controller that declares ``uses_blas = False`` (``pd``) gets no thread limit in ``step``:
    setting and restoring the libraries' threads would cost it more than its law."""
    from mjquad.control.pd import SaturatedPD

    class Spy(SaturatedPD):
        def compute(self, t, state, ref):
            self.seen = _blas_threads()
            return super().compute(t, state, ref)

    spy = Spy()
    before, _ = _one_tick_under_two_user_threads("pd", spy)
    assert not SaturatedPD.uses_blas and 2 in before and spy.seen == before
