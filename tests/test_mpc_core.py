"""The generic linear MPC (docs/controllers.md#linear-mpc): prediction, cost, constraints, both solvers, fallbacks."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from mjquad.control import mpc_core
from mjquad.control.linear_model import LinearModel
from mjquad.control.mpc_core import SOURCE_QP, SOURCE_SAFE, SOURCE_SHIFTED, SOURCE_UNCONSTRAINED, ExtraSpec, ExtraStep, LinearMPC
from mjquad.control.qp import QP_SOLVERS, SolverSettings
from mjquad.errors import ConfigError

EPS_MACH = np.finfo(float).eps


def random_model(seed: int, n=4, m=2, p=2, radius=1.05, dt=0.1) -> LinearModel:
    """A random discrete model with spectral radius ``radius`` (slightly unstable by default)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    return LinearModel(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), dt)


def double_integrator(dt=0.1) -> LinearModel:
    """One axis: position and velocity, input the acceleration [m/s²]."""
    return LinearModel([[1.0, dt], [0.0, 1.0]], [[dt * dt / 2], [dt]], [[1.0, 0.0]], dt)


def rollout(model: LinearModel, x0, u_prev, du, hp):
    """x(k+1) = A x + B u step by step, u = u(k−1) + Σ Δu, Δu = 0 beyond Hu."""
    x, u, xs = np.array(x0, float), np.array(u_prev, float), []
    for i in range(hp):
        if i < len(du):
            u = u + du[i]
        x = model.A @ x + model.B @ u
        xs.append(x)
    return np.array(xs)


# ---------------------------------------------------------------------- prediction
@pytest.mark.parametrize("hp, hu, hw", [(12, 5, 3), (8, 8, 1), (10, 1, 10), (30, 6, 1)])
def test_prediction_equals_step_by_step_rollout(hp, hu, hw):
    model = random_model(hp + hu)
    mpc = LinearMPC(model, hp, hu, hw, Q=1.0, R=0.1)
    rng = np.random.default_rng(7)
    x, u, du = rng.standard_normal(4), rng.standard_normal(2), rng.standard_normal((hu, 2))
    ref = rollout(model, x, u, du, hp)
    X = mpc.predict(x, u, du)
    scale = np.abs(ref).max()  # 1.05^30 ≈ 4: powers of A stay moderate here
    np.testing.assert_allclose(X, ref, rtol=1e-9, atol=1e-9 * scale)
    Y = mpc.predict_outputs(x, u, du)
    np.testing.assert_allclose(Y, ref[hw - 1 :] @ model.C.T, rtol=1e-9, atol=1e-9 * scale)


def test_theta_is_block_lower_triangular_toeplitz():
    model = random_model(1)
    hp, hu, n, m = 9, 4, 4, 2
    mpc = LinearMPC(model, hp, hu, 1, Q=1.0, R=0.1)
    Th = mpc.Theta.reshape(hp, n, hu, m)
    S = [np.zeros((n, m))]
    for _ in range(hp):
        S.append(model.A @ S[-1] + model.B)  # S_i = Σ_{l<i} A^l B
    for i in range(1, hp + 1):
        for j in range(hu):
            block = Th[i - 1, :, j, :]
            if j >= i:  # Δu(k+j) cannot act on x(k+i) for j ≥ i
                assert not block.any()
            else:
                np.testing.assert_allclose(block, S[i - j], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mpc.Upsilon.reshape(hp, n, m), np.array(S[1:]), rtol=1e-12, atol=1e-12)
    assert not mpc.Theta.flags.writeable


# ---------------------------------------------------------------------- least squares
def normal_equation_rhs(mpc: LinearMPC, x, u, T):
    """Θ_yᵀ·blockdiag(Q(i))·ε, the right-hand side of H·ΔU = Θᵀ Q ε."""
    eps = np.ravel(T) - mpc.Psi_y @ x - mpc.Upsilon_y @ u
    Qb = np.zeros((mpc.n_y, mpc.n_y))
    for i, q in enumerate(mpc.Q):
        Qb[i * mpc.p : (i + 1) * mpc.p, i * mpc.p : (i + 1) * mpc.p] = q
    return mpc.Theta_y.T @ Qb @ eps


def test_qr_solution_equals_normal_equations_on_a_well_conditioned_problem():
    model = random_model(2, radius=0.9)
    mpc = LinearMPC(model, 15, 5, 2, Q=np.diag([1.0, 2.0]), R=np.diag([0.5, 0.2]))
    assert np.linalg.cond(mpc.H) < 1e6
    rng = np.random.default_rng(0)
    x, u, T = rng.standard_normal(4), rng.standard_normal(2), rng.standard_normal((14, 2))
    du_qr = mpc.least_squares(x, u, T)
    du_ne = np.linalg.solve(mpc.H, normal_equation_rhs(mpc, x, u, T))
    # both are backward stable here: the difference is ≲ cond(H)·ε_mach relative
    np.testing.assert_allclose(du_qr, du_ne, rtol=0, atol=1e-10 * np.abs(du_ne).max())


@pytest.mark.parametrize("hp, hu, reused", [(15, 5, False), (100, 60, True)])
def test_least_squares_reusing_the_reference_product_equals_a_fresh_solve(hp, hu, reused):
    """The reference's product K_T·T is reused while T is unchanged (large K_T only): a step
    with the same T, a T changed in place in the caller's array, and T back again give the
    minimiser a fresh core computes (the same arithmetic, so equal to rounding: 1e-12 of ΔU).
    Both sizes: one below the reuse threshold (K applied whole), one above it.
    """
    model = random_model(11, radius=0.9)
    mk = lambda: LinearMPC(model, hp, hu, 1, Q=1.0, R=0.1)  # noqa: E731
    mpc = mk()
    assert mpc._reuse_T == reused == (hu * model.n_inputs * hp * model.n_outputs >= mpc_core.REUSE_MIN_ENTRIES)
    rng = np.random.default_rng(4)
    T = rng.standard_normal((hp, 2))
    T0 = T.copy()
    for k in range(4):
        x, u = rng.standard_normal(4), rng.standard_normal(2)
        if k == 2:
            T[3, 1] += 0.5  # the same array, changed in place
        if k == 3:
            T[:] = T0
        du = mpc.solve(x, u, T).du.reshape(-1)
        ref = mk().least_squares(x, u, T)
        np.testing.assert_allclose(du, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_qr_stays_accurate_where_inverting_H_does_not():
    """Nearly collinear inputs, R = 0: cond(M) ≈ 6e7, so cond(H) = cond(M)² ≈ 3e15.

    A consistent reference (zero residual) makes the true ΔU known. Householder QR is
    backward stable for least squares, forward error ≲ cond(M)·ε_mach ≈ 1e-8; forming and
    inverting H loses cond(H)·ε_mach ≈ 1, i.e. every digit.
    """
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 4))
    A *= 0.95 / np.max(np.abs(np.linalg.eigvals(A)))
    b, v = rng.standard_normal(4), rng.standard_normal(4)
    C = rng.standard_normal((2, 4))
    model = LinearModel(A, np.column_stack([b, b + 1e-6 * v]), C, 0.1)
    mpc = LinearMPC(model, 20, 4, 1, Q=1.0, R=0.0)
    cond_M = np.linalg.cond(mpc.Theta_y)
    assert cond_M > 1e7
    du_true = rng.standard_normal(8)
    x, u = rng.standard_normal(4), rng.standard_normal(2)
    T = mpc.predict_outputs(x, u, du_true)
    def rel(d):
        return np.linalg.norm(d - du_true) / np.linalg.norm(du_true)

    err_qr = rel(mpc.least_squares(x, u, T))
    err_inv = rel(np.linalg.inv(mpc.H) @ normal_equation_rhs(mpc, x, u, T))
    assert err_qr <= 10 * cond_M * EPS_MACH
    assert err_inv > 1e-3 and err_inv > 1e3 * err_qr


def test_per_step_weights_match_an_explicit_least_squares_problem():
    """Q(i) for i = Hw…Hp and R(i) for i = 0…Hu−1, built by hand and solved by lstsq."""
    model = random_model(5, radius=0.95)
    hp, hu, hw, p, m = 10, 3, 4, 2, 2
    rng = np.random.default_rng(5)
    Qs = np.array([np.diag(rng.uniform(0, 2, p)) for _ in range(hp - hw + 1)])
    Qs[0] = 0.0  # a zero weight is allowed
    Rs = np.array([np.diag(rng.uniform(0.1, 1, m)) for _ in range(hu)])
    mpc = LinearMPC(model, hp, hu, hw, Q=Qs, R=Rs)
    x, u, T = rng.standard_normal(4), rng.standard_normal(2), rng.standard_normal((hp - hw + 1, p))
    rows, rhs = [], []
    eps = T.ravel() - mpc.Psi_y @ x - mpc.Upsilon_y @ u
    for i in range(hp - hw + 1):
        s = np.sqrt(np.diag(Qs[i]))[:, None]
        rows.append(s * mpc.Theta_y[i * p : (i + 1) * p])
        rhs.append(s[:, 0] * eps[i * p : (i + 1) * p])
    for j in range(hu):
        blk = np.zeros((m, hu * m))
        blk[:, j * m : (j + 1) * m] = np.diag(np.sqrt(np.diag(Rs[j])))
        rows.append(blk)
        rhs.append(np.zeros(m))
    ref = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    np.testing.assert_allclose(mpc.least_squares(x, u, T), ref, rtol=1e-9, atol=1e-12)


def test_the_step_never_factors_or_inverts(monkeypatch):
    model = random_model(4, radius=0.9)
    mpc = LinearMPC(model, 10, 3, 1, Q=1.0, R=0.1, u_min=-0.01, u_max=0.01)

    def forbidden(*a, **k):
        raise AssertionError("factorisation or inverse during a step")

    for mod, name in ((np.linalg, "inv"), (np.linalg, "solve"), (mpc_core.scipy.linalg, "qr"), (mpc_core.scipy.linalg, "inv")):
        monkeypatch.setattr(mod, name, forbidden)
    rng = np.random.default_rng(1)
    for _ in range(3):
        sol = mpc.solve(rng.standard_normal(4), np.zeros(2), rng.standard_normal((10, 2)))
        assert np.isfinite(sol.u).all()


# ---------------------------------------------------------------------- OSQP vs least squares
@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_qp_equals_least_squares_when_no_constraint_is_active(solver):
    model = random_model(6, radius=0.9)
    kw = dict(Q=1.0, R=0.3, u_min=-50.0, u_max=50.0, du_min=-20.0, du_max=20.0)
    fast = LinearMPC(model, 12, 4, 1, **kw)
    always_qp = LinearMPC(model, 12, 4, 1, settings=SolverSettings(shortcut=False, qp_solver=solver), **kw)
    rng = np.random.default_rng(2)
    x, u, T = rng.standard_normal(4), rng.standard_normal(2), rng.standard_normal((12, 2))
    a, b = fast.solve(x, u, T), always_qp.solve(x, u, T)
    assert a.source == SOURCE_UNCONSTRAINED and b.source == SOURCE_QP and b.status == "solved"
    np.testing.assert_array_equal(a.du.ravel(), fast.least_squares(x, u, T))
    # OSQP stops when its dual residual ‖P z + q‖∞ ≤ eps_abs + eps_rel·scale; with no active
    # constraint the solution error is then ≤ that residual / λ_min(P) (DAQP, starting from the
    # least-squares minimiser with an empty active set, returns it to rounding)
    s = always_qp.settings
    P = 2 * always_qp.H
    q = always_qp.qp_gradient(x, u, T)
    tol = (s.eps_abs + s.eps_rel * max(np.abs(q).max(), np.abs(P).max())) / np.linalg.eigvalsh(P).min()
    np.testing.assert_allclose(b.du, a.du, rtol=0, atol=10 * tol)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=10 * tol)


def _cvxpy_solution(mpc: LinearMPC, x, u, T, extra: tuple | None = None):
    """The same QP written independently in CVXPY (states by the model equations)."""
    import cvxpy as cp  # a dev dependency (pyproject [dev])
    model, hp, hu, m = mpc.model, mpc.hp, mpc.hu, mpc.m
    dU = cp.Variable((hu, m))
    cons, cost = [], 0
    xk, uk = x, u
    for i in range(hp):
        if i < hu:
            uk = uk + dU[i]
            cons += [mpc.du_min[i] <= dU[i], dU[i] <= mpc.du_max[i]] if np.isfinite(mpc.du_max[i]).all() else []
            cons += [mpc.u_min[i] <= uk, uk <= mpc.u_max[i]] if np.isfinite(mpc.u_max[i]).all() else []
        xk = model.A @ xk + model.B @ uk
        if np.isfinite(mpc.y_max[i]).all():
            cons += [mpc.y_min[i] <= mpc.C_con @ xk, mpc.C_con @ xk <= mpc.y_max[i]]
        if i + 1 >= mpc.hw:
            e = model.C @ xk - T[i + 1 - mpc.hw]
            cost += cp.quad_form(e, mpc.Q[i + 1 - mpc.hw])
    for j in range(hu):
        cost += cp.quad_form(dU[j], mpc.R[j])
    s = None
    if extra is not None:
        q_du, row, hi, w = extra
        s = cp.Variable(1)
        cost += q_du @ cp.vec(dU, order="C") + w * cp.sum_squares(s)
        cons += [row @ cp.vec(dU, order="C") - s <= hi, s >= 0]
    cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.CLARABEL)
    return dU.value.ravel(), (None if s is None else s.value)


def test_constrained_qp_matches_an_independent_cvxpy_formulation():
    """Slew, range and output constraints all translated into rows on ΔU."""
    model = double_integrator()
    mpc = LinearMPC(
        model, 20, 5, 1, Q=1.0, R=0.05, u_min=-1.0, u_max=1.0, du_min=-0.4, du_max=0.4, y_min=-np.inf, y_max=1.2
    )
    x, u = np.array([0.0, 0.0]), np.array([0.0])
    T = np.full((20, 1), 2.0)  # a far target: every constraint type pulls
    sol = mpc.solve(x, u, T)
    assert sol.source == SOURCE_QP and sol.status == "solved"
    ref, _ = _cvxpy_solution(mpc, x, u, T)
    np.testing.assert_allclose(sol.du.ravel(), ref, atol=1e-4)
    # the applied move respects the slew and range limits exactly (the plan itself to OSQP's
    # tolerance; the applied first move is clipped into its boxes)
    assert abs(sol.u[0] - u[0]) <= 0.4 and abs(sol.u[0]) <= 1.0
    assert abs(sol.du[0, 0]) <= 0.4 + mpc.settings.violation_tol
    X = mpc.predict(x, u, sol.du)
    assert X[:, 0].max() <= 1.2 + mpc.settings.violation_tol


def test_shortcut_is_the_qp_solution_and_skips_osqp():
    model = double_integrator()
    mpc = LinearMPC(model, 20, 5, 1, Q=1.0, R=0.05, u_min=-1.0, u_max=1.0)
    sol = mpc.solve(np.zeros(2), np.zeros(1), np.full((20, 1), 0.05))
    assert sol.source == SOURCE_UNCONSTRAINED
    assert mpc.counts["qp_solves"] == 0 and mpc.counts["unconstrained_shortcut"] == 1
    ref, _ = _cvxpy_solution(mpc, np.zeros(2), np.zeros(1), np.full((20, 1), 0.05))
    np.testing.assert_allclose(sol.du.ravel(), ref, atol=1e-6)


# ---------------------------------------------------------------------- extensions (obstacle MPC)
def make_extra(mpc_kwargs=None):
    """One extra row Σ_j Δu_j − s ≤ hi with a slack s ≥ 0 of weight w (a softened half-plane)."""
    model = double_integrator()
    hu = 5
    spec = ExtraSpec(
        n_vars=1,
        weight=np.array([50.0]),
        lower=np.array([0.0]),
        upper=np.array([np.inf]),
        pattern_du=np.ones((1, hu), dtype=bool),
        pattern_s=np.ones((1, 1), dtype=bool),
    )
    return LinearMPC(model, 20, hu, 1, Q=1.0, R=0.05, u_min=-1.0, u_max=1.0, extra=spec, **(mpc_kwargs or {}))


def test_extra_variables_rows_and_linear_cost_match_cvxpy():
    mpc = make_extra()
    x, u, T = np.zeros(2), np.zeros(1), np.full((20, 1), 1.0)
    q_du = np.array([0.3, -0.1, 0.0, 0.2, 0.0])
    row = np.array([1.0, 1.0, 1.0, 0.0, 0.0])  # explicit zeros inside the declared pattern
    hi = 0.2
    step = ExtraStep(q_du=q_du, rows_du=row[None, :], rows_s=np.array([[-1.0]]), upper=np.array([hi]))
    sol = mpc.solve(x, u, T, step)
    assert sol.source == SOURCE_QP
    ref_du, ref_s = _cvxpy_solution(mpc, x, u, T, (q_du, row, hi, 50.0))
    np.testing.assert_allclose(sol.du.ravel(), ref_du, atol=1e-4)
    np.testing.assert_allclose(sol.s, ref_s, atol=1e-4)
    assert sol.s[0] > 0  # the soft row is violated a little: the slack carries it
    # a new row value each step (same pattern) is taken: a looser row becomes inactive
    sol2 = mpc.solve(x, u, T, ExtraStep(q_du=q_du, rows_du=0.01 * row[None, :], rows_s=np.array([[-1.0]]), upper=np.array([hi])))
    ref2, _ = _cvxpy_solution(mpc, x, u, T, (q_du, 0.01 * row, hi, 50.0))
    np.testing.assert_allclose(sol2.du.ravel(), ref2, atol=1e-4)


def test_linear_cost_on_the_shortcut_path_is_folded_into_least_squares():
    mpc = make_extra()
    x, u, T = np.zeros(2), np.zeros(1), np.full((20, 1), 0.05)
    q_du = np.array([0.01, 0.0, -0.02, 0.0, 0.0])
    sol = mpc.solve(x, u, T, ExtraStep(q_du=q_du))  # rows without bounds are inactive
    assert sol.source == SOURCE_UNCONSTRAINED and sol.s[0] == 0.0
    # normal equations of V + q·ΔU: H ΔU = Θᵀ Q ε − q/2
    expected = np.linalg.solve(mpc.H, normal_equation_rhs(mpc, x, u, T) - q_du / 2)
    np.testing.assert_allclose(sol.du.ravel(), expected, rtol=1e-9, atol=1e-12)


def test_extra_values_outside_the_pattern_or_of_wrong_length_are_rejected():
    model = double_integrator()
    spec = ExtraSpec(1, np.array([1.0]), np.array([0.0]), np.array([np.inf]), np.eye(1, 5, dtype=bool), np.ones((1, 1), dtype=bool))
    mpc = LinearMPC(model, 20, 5, 1, Q=1.0, R=0.05, extra=spec)
    x, u, T = np.zeros(2), np.zeros(1), np.zeros((20, 1))
    with pytest.raises(ValueError, match="pattern"):
        mpc.solve(x, u, T, ExtraStep(rows_du=np.ones((1, 5))))
    with pytest.raises(ValueError, match="q_du"):
        mpc.solve(x, u, T, ExtraStep(q_du=np.ones(4)))
    with pytest.raises(ValueError, match="upper"):
        mpc.solve(x, u, T, ExtraStep(upper=np.ones(2)))
    with pytest.raises(ValueError, match="ExtraSpec"):
        LinearMPC(model, 20, 5, 1, Q=1.0, R=0.05).solve(x, u, T, ExtraStep())


# ---------------------------------------------------------------------- failures and fallbacks
def infeasible_setup():
    """A double integrator whose output limit y ≥ 5 m at every step cannot be met from rest."""
    model = double_integrator()
    return LinearMPC(model, 10, 4, 1, Q=1.0, R=0.1, u_min=-1.0, u_max=1.0, y_min=-10.0, y_max=10.0)


def test_infeasible_problem_falls_back_to_the_shifted_plan_then_the_safe_input(caplog):
    mpc = infeasible_setup()
    x, u, T = np.zeros(2), np.zeros(1), np.full((10, 1), 3.0)
    good = mpc.solve(x, u, T, t=0.0)
    assert not good.fallback
    plan_u = u + np.cumsum(good.du[:, 0])
    far = np.array([50.0, 0.0])  # 50 m away: |y| ≤ 10 m is infeasible within 1 s at 1 m/s²
    applied = good.u
    with caplog.at_level(logging.WARNING, logger="mjquad.mpc"):
        sols = [mpc.solve(far, applied, T, t=0.1 * (k + 1)) for k in range(5)]
    # Hu − 1 = 3 shifted-plan ticks: the inputs the last plan scheduled for them (clipped into
    # the range box, which OSQP's plan meets only to its tolerance), then safe
    assert [s.source for s in sols] == [SOURCE_SHIFTED] * 3 + [SOURCE_SAFE] * 2
    np.testing.assert_allclose([s.u[0] for s in sols[:3]], np.clip(plan_u[1:4], -1.0, 1.0), rtol=0, atol=1e-15)
    assert max(abs(s.u[0]) for s in sols) <= 1.0
    assert all(s.u[0] == 0.0 for s in sols[3:])
    assert all(s.status == "primal_infeasible" for s in sols)
    st = mpc.stats()
    assert st["failures"] == 5 and st["fallbacks"] == 5
    assert st["fallback_shifted"] == 3 and st["fallback_safe"] == 2
    assert st["max_consecutive_failures"] == 5
    assert st["qp_status_counts"]["primal_infeasible"] == 5
    assert len([r for r in caplog.records if "MPC solve failed" in r.message]) == 5
    # recovery: a feasible step is solved again
    assert not mpc.solve(x, np.zeros(1), T).fallback
    assert mpc.stats()["max_consecutive_failures"] == 5


def test_iteration_limit_is_a_failure_unless_the_answer_is_feasible():
    model = double_integrator()
    mpc = LinearMPC(model, 20, 5, 1, Q=1.0, R=0.05, u_min=-1.0, u_max=1.0, settings=SolverSettings(max_iter=1))
    sol = mpc.solve(np.zeros(2), np.zeros(1), np.full((20, 1), 5.0))
    assert mpc.status_counts == {"max_iter_reached": 1}
    assert sol.source == SOURCE_SAFE and sol.u[0] == 0.0  # no earlier plan: the safe input
    assert mpc.stats()["fallbacks"] == 1


def test_bad_step_arguments_raise_value_error():
    mpc = infeasible_setup()
    with pytest.raises(ValueError):
        mpc.solve(np.zeros(3), np.zeros(1), np.zeros((10, 1)))
    with pytest.raises(ValueError):
        mpc.solve(np.zeros(2), np.zeros(1), np.zeros((9, 1)))
    with pytest.raises(ValueError, match="non-finite"):
        mpc.solve(np.array([np.nan, 0.0]), np.zeros(1), np.zeros((10, 1)))


def test_warnings_are_limited_but_every_fallback_is_counted(caplog):
    mpc = infeasible_setup()
    with caplog.at_level(logging.DEBUG, logger="mjquad.mpc"):
        for k in range(mpc_core.FALLBACK_WARNINGS + 5):
            mpc.solve(np.array([50.0, 0.0]), np.zeros(1), np.zeros((10, 1)), t=float(k))
    warn = [r for r in caplog.records if r.levelno == logging.WARNING]
    debug = [r for r in caplog.records if r.levelno == logging.DEBUG]
    assert len(warn) == mpc_core.FALLBACK_WARNINGS and len(debug) == 5
    assert mpc.stats()["fallbacks"] == mpc_core.FALLBACK_WARNINGS + 5


def test_public_osqp_wrapper_path_gives_the_same_answers():
    model = double_integrator()
    kw = dict(Q=1.0, R=0.05, u_min=-1.0, u_max=1.0, du_min=-0.4, du_max=0.4)
    a = LinearMPC(model, 20, 5, 1, settings=SolverSettings(qp_solver="osqp"), **kw)
    b = LinearMPC(model, 20, 5, 1, settings=SolverSettings(qp_solver="osqp", fast_path=False), **kw)
    assert a._qp.ext is not None and b._qp.ext is None
    T = np.full((20, 1), 2.0)
    ua, ub = np.zeros(1), np.zeros(1)
    x = np.zeros(2)
    for _ in range(5):
        sa, sb = a.solve(x, ua, T), b.solve(x, ub, T)
        np.testing.assert_array_equal(sa.du, sb.du)
        ua, ub = sa.u, sb.u
        x = model.A @ x + model.B @ ua


# ---------------------------------------------------------------------- validation
def base(**over):
    kw = dict(model=double_integrator(), hp=10, hu=3, hw=1, Q=1.0, R=0.1)
    kw.update(over)
    return kw


@pytest.mark.parametrize(
    "over, field",
    [
        (dict(hu=11), "hu"),
        (dict(hw=11), "hw"),
        (dict(hp=0), "hp"),
        (dict(hu=2.5), "hu"),
        (dict(Q=-1.0), "Q[1]"),
        (dict(Q=np.array([[1.0, 2.0], [0.0, 1.0]])), "Q"),
        (dict(Q=np.ones((3, 3))), "Q"),
        (dict(Q=np.ones((4, 1, 1))), "Q"),
        (dict(R=np.array([[[-0.1]]] * 3)), "R[0]"),
        (dict(R=np.ones(2)), "R"),
        (dict(Q=0.0, R=0.0), "R"),
        (dict(u_min=1.0, u_max=0.0), "u"),
        (dict(du_min=np.ones((3, 1)), du_max=np.zeros((3, 1))), "du"),
        (dict(y_min=2.0, y_max=1.0), "y"),
        (dict(u_min=np.ones(2)), "u_min"),
        (dict(u_max=np.nan), "u_max"),
        (dict(u_min=0.5, u_max=1.0), "u_safe"),
        (dict(model=LinearModel([[0.0]], [[1.0]], [[1.0]])), "model"),
        (dict(C_con=np.ones((1, 3))), "C_con"),
        (dict(settings="fast"), "settings"),
    ],
)
def test_bad_configurations_are_config_errors_at_construction(over, field):
    with pytest.raises(ConfigError) as e:
        LinearMPC(**base(**over))
    assert e.value.field == field, str(e.value)


def test_q_not_positive_semidefinite_names_the_step():
    Qs = np.ones((10, 1, 1))
    Qs[4] = -1.0
    with pytest.raises(ConfigError, match="positive semidefinite") as e:
        LinearMPC(**base(Q=Qs))
    assert e.value.field == "Q[5]"


@pytest.mark.parametrize(
    "kw, field",
    [(dict(eps_abs=0.0), "SolverSettings.eps_abs"), (dict(max_iter=0), "SolverSettings.max_iter"), (dict(warm_start="x"), "SolverSettings.warm_start"), (dict(max_shift=-1), "SolverSettings.max_shift"), (dict(time_limit_s=0.0), "SolverSettings.time_limit_s"), (dict(qp_solver="cplex"), "SolverSettings.qp_solver"), (dict(budget_fraction=0.0), "SolverSettings.budget_fraction"), (dict(budget_fraction=1.5), "SolverSettings.budget_fraction")],
)
def test_bad_solver_settings(kw, field):
    with pytest.raises(ConfigError) as e:
        SolverSettings(**kw)
    assert e.value.field == field


@pytest.mark.parametrize(
    "spec_kw, field",
    [
        (dict(weight=np.array([-1.0])), "extra.weight"),
        (dict(weight=np.array([0.0]), lower=np.array([-np.inf])), "extra.weight"),
        (dict(lower=np.array([1.0]), upper=np.array([0.0])), "extra"),
        (dict(pattern_du=np.ones((1, 4), dtype=bool)), "extra.pattern_du"),
        (dict(pattern_s=np.ones((2, 1), dtype=bool)), "extra.pattern_s"),
        (dict(n_vars=2), "extra.weight"),
    ],
)
def test_bad_extra_specs(spec_kw, field):
    kw = dict(n_vars=1, weight=np.array([1.0]), lower=np.array([0.0]), upper=np.array([np.inf]), pattern_du=np.ones((1, 3), dtype=bool), pattern_s=np.ones((1, 1), dtype=bool))
    kw.update(spec_kw)
    with pytest.raises(ConfigError) as e:
        LinearMPC(**base(extra=ExtraSpec(**kw)))
    assert e.value.field == field


def test_q_must_be_symmetric():
    with pytest.raises(ConfigError, match="symmetric") as e:
        LinearMPC(random_model(1), 5, 2, 1, Q=np.array([[1.0, 0.5], [0.0, 1.0]]), R=0.1)
    assert e.value.field == "Q[1]"


def test_shifted_plan_continues_the_last_prediction():
    """What a composer linearises about: from x(k+1) and u(k), the shifted moves reproduce the
    last plan's predicted states one step on (exactly, when the model is the plant)."""
    model = random_model(8, radius=0.97)
    mpc = LinearMPC(model, 15, 5, 1, Q=1.0, R=0.2)
    rng = np.random.default_rng(4)
    x, u, T = rng.standard_normal(4), rng.standard_normal(2), rng.standard_normal((15, 2))
    sol = mpc.solve(x, u, T)
    X_old = mpc.predict(x, u, sol.du)
    shifted = mpc.shifted_plan()
    np.testing.assert_array_equal(shifted[:-1], sol.du[1:])
    assert not shifted[-1].any()
    x_next = model.A @ x + model.B @ sol.u
    X_new = mpc.predict(x_next, sol.u, shifted)
    np.testing.assert_allclose(X_new[:-1], X_old[1:], rtol=1e-10, atol=1e-10 * np.abs(X_old).max())
