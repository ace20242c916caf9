"""``nmpc[backend=acados]``: the acados back-end (mjquad/control/nmpc_acados.py) against the numpy
one on heavy-x's 5 m/s circle (the same OCP: the same first input from the same guess, the same
cost, the same optimum), its closed loop against the agile target, its cache, and the error
without the extra.

The acados tests run only where the ``acados`` extra is installed (``pip install 'mjquad[acados]'``,
with a C compiler for the solver it generates); the configuration checks run everywhere.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from test_nmpc import HEAVY_X_TARGET_M, SETTLE_S, _hop, circle, fly, recorded_heavy_circle, rms_after

from mjquad.control import nmpc, rti
from mjquad.errors import ConfigError
from mjquad.simulation.prepare import prepare

#: Ticks after settling where the back-ends are compared (about 0, 0.74 and 1.48 s in: three
#: points of the circle, 1/5 of a lap apart).
TICKS_AFTER_SETTLING = (0, 37, 74)


@pytest.fixture(scope="module")
def acados_extra(tmp_path_factory):
    """The acados extra (skips without it), with the generated solvers cached in a directory of
    this test session (so the generation and the cache are exercised here, not a user's cache).
    """
    pytest.importorskip("acados.acados_template", reason="the acados extra is not installed (pip install 'mjquad[acados]')")
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: acados compiles the solver it generates")
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def numpy_circle(acados_extra):
    """heavy-x on the 5 m/s circle with the numpy back-end, 7 s, every iteration recorded."""
    prep, log, _, rec = recorded_heavy_circle()
    return prep, log, rec


def _acados_like(ctrl, dt_s: float):
    """An AcadosRTISolver on the numpy controller's problem (model, grid, weights, tilt cone)."""
    from mjquad.control.nmpc_acados import AcadosRTISolver

    s = ctrl.solver
    return AcadosRTISolver(ctrl.model, ctrl.grid, s.weights, shift_s=dt_s, cos_tilt_min=s.cos_tilt_min, obstacles=s.obstacles)


def _hover(ctrl) -> float:
    return ctrl.model.mass_kg * ctrl.model.gravity_mps2 / ctrl.model.input_size


# ------------------------------------------------------------------------ without the extra


def test_without_the_extra_the_backend_is_a_config_error(monkeypatch):
    monkeypatch.setattr(nmpc, "acados_available", lambda: False)
    with pytest.raises(ConfigError, match=r"nmpc\.backend.*mjquad\[acados\]"):
        prepare(circle(5.0, "heavy-x"), "nmpc[backend=acados]", 0)


def test_an_unknown_backend_is_a_config_error():
    """A value outside the choices names the knob (as a spec's knob: ``controller.backend``)."""
    with pytest.raises(ConfigError, match=r"backend: expected one of \['numpy', 'acados'\]"):
        prepare(circle(5.0, "heavy-x"), "nmpc[backend=casadi]", 0)
    with pytest.raises(ConfigError, match=r"acados_qp: expected one of \['partial', 'full'\]"):
        prepare(circle(5.0, "heavy-x"), "nmpc[acados_qp=sparse]", 0)


# ------------------------------------------------------------------------ the same OCP


def test_first_input_agrees_with_numpy(numpy_circle):
    """From the guess numpy's iteration started from at a tick (its x̄, ū, u_prev, x̂ and reference),
    one acados SQP_RTI iteration gives numpy's first input within 10⁻³ of the hover thrust.

    Both are one Gauss–Newton step of the same OCP from the same point; they differ only at second
    order: numpy's attitude-error Jacobian is the identity where acados differentiates the Log
    (relative θ²/12 ≈ 10⁻⁴ at the attitude error θ ≲ 0.03 rad), acados' quaternion gap is a
    difference of four numbers where numpy's is a Log (equal to second order in the gap, itself
    second order after an RTI step), and HPIPM stops at its tolerance where numpy's QP is exact.
    10⁻³ of the hover thrust is ten times the first and five times below the RTI's own distance
    to the optimum (test_nmpc's 0.5 %); a formulation error (a weight off by acados' Δt scaling,
    a node off by one) moves the input by percents.
    """
    prep, log, rec = numpy_circle
    ctrl = prep.controllers[0]
    a = _acados_like(ctrl, log.control_dt_s)
    settle = int(SETTLE_S / log.control_dt_s)
    for k in TICKS_AFTER_SETTLING:
        (xbar, ubar, u_prev, x0, ref), u_np, ok = rec.ticks[settle + k]
        assert ok
        a.x, a.u, a.u_prev = xbar.copy(), ubar.copy(), u_prev.copy()
        res = a.iterate(x0, ref)
        assert res.ok, res
        assert np.max(np.abs(a.u[0] - u_np)) <= 1e-3 * _hover(ctrl), (a.u[0], u_np)


def test_converged_it_is_the_same_optimum_and_cost(numpy_circle):
    """Iterated to convergence at a tick, acados' SQP reaches numpy's converged SQP within 10⁻⁴ of
    the hover thrust (the two fixed points differ only by numpy's Gauss–Newton attitude Jacobian,
    the bound test_nmpc argues against IPOPT), and its cost is the numpy back-end's: acados'
    ½‖y − y_ref‖²_W summed with its stage scaling equals ½ :meth:`RTISolver.cost` of the same inputs
    (the tilt cone inactive: no slack), to 10⁻⁸ relative. What is left is the difference of acados'
    own iterate and the one read back, the inputs clipped into their bounds, which HPIPM's interior
    point approaches to its tolerance (10⁻⁸ on its residuals by default): first order in that, and
    a weight misplaced by one node or one Δt would be off by percents.
    """
    prep, log, rec = numpy_circle
    ctrl = prep.controllers[0]
    a = _acados_like(ctrl, log.control_dt_s)
    s = rti.RTISolver(ctrl.model, ctrl.grid, ctrl.solver.weights, shift_s=log.control_dt_s,
                      cos_tilt_min=ctrl.solver.cos_tilt_min)
    (xbar, ubar, u_prev, x0, ref), _, _ = rec.ticks[int(SETTLE_S / log.control_dt_s) + TICKS_AFTER_SETTLING[1]]
    for solver in (a, s):
        solver.x, solver.u, solver.u_prev = xbar.copy(), ubar.copy(), u_prev.copy()
        solver.solve(x0, ref, iterations=30, tol=1e-10)
    assert np.max(np.abs(a.u - s.u)) <= 1e-4 * _hover(ctrl), np.abs(a.u - s.u).max()
    j_acados = a._solver.get_cost()
    assert j_acados == pytest.approx(0.5 * a.cost(x0, ref), rel=1e-8)


def test_the_prediction_is_the_models_rk4(numpy_circle):
    """acados' discrete dynamics are the model's RK4 step (quaternion renormalised): converged (no
    gaps), its states are the model's rollout of its inputs on the grid, to the rounding of 20
    steps (10⁻⁹ m; a different integrator, acados' own ERK without the renormalisation, or a
    node's Δt off, would be off by millimetres)."""
    prep, log, rec = numpy_circle
    ctrl = prep.controllers[0]
    a = _acados_like(ctrl, log.control_dt_s)
    (xbar, ubar, u_prev, x0, ref), _, _ = rec.ticks[int(SETTLE_S / log.control_dt_s)]
    a.x, a.u, a.u_prev = xbar.copy(), ubar.copy(), u_prev.copy()
    a.solve(x0, ref, iterations=30, tol=1e-10)
    x = np.empty_like(a.x)
    x[0] = x0
    for k in range(a.n):
        x[k + 1] = ctrl.model.step(x[k], a.u[k], float(ctrl.grid.dt_s[k]), clip=False)
    assert np.abs(x[:, 0:3] - a.x[:, 0:3]).max() <= 1e-9


# ------------------------------------------------------------------------ the closed loop


def test_heavy_x_tracks_the_5mps_circle_with_acados(acados_extra):
    """The agile target with the acados back-end (rms ≤ HEAVY_X_TARGET_M after settling), every
    tick's rotor thrusts within their ctrlrange (never clipped by the plant), no failed QP."""
    prep, log, _ = fly(circle(5.0, "heavy-x", duration_s=SETTLE_S + 2.0), "nmpc[backend=acados]")
    vp = prep.world.vehicles[0]
    assert rms_after(log) <= HEAVY_X_TARGET_M
    lo, hi = np.array(vp.ctrl_range, dtype=float).T
    assert ((log.ctrl >= lo) & (log.ctrl <= hi)).all() and not log.saturated.any()
    assert prep.controllers[0].stats()["qp_failures"] == 0


def test_a_saturating_hop_holds_every_limit_with_acados(acados_extra):
    """test_nmpc's saturating hop with the acados back-end: rotor thrusts at their bounds for part
    of it, never beyond, and the tilt cone (acados' soft rows, a slack per stage) held within the
    linearisation's second-order remainder over a tick, (ω T)²/2 of the cone's cosine."""
    prep, log, _ = _hop("nmpc[backend=acados]")
    vp, c = prep.world.vehicles[0], prep.controllers[0]
    lo, hi = np.array(vp.ctrl_range, dtype=float).T
    assert ((log.ctrl >= lo) & (log.ctrl <= hi)).all() and not log.saturated.any()
    assert np.isclose(log.ctrl, hi).any() or np.isclose(log.ctrl, lo).any(), "the hop saturates a rotor"
    cos_tilt = np.cos(log.euler[:, 0, 0]) * np.cos(log.euler[:, 0, 1])
    slack = 0.5 * (float(np.abs(log.euler_rates).max()) * log.control_dt_s) ** 2
    assert cos_tilt.min() >= np.cos(np.radians(c.tilt_limit_deg)) - slack
    assert c.stats()["qp_failures"] == 0


def test_the_generated_solver_is_cached_once_per_problem(acados_extra, numpy_circle):
    """A second solver of the same problem reuses the generated code (one cache entry, its build
    marker untouched); another shape (50 nodes) gets its own."""
    from mjquad.control.nmpc_acados import cache_root

    prep, log, _ = numpy_circle
    ctrl = prep.controllers[0]
    _acados_like(ctrl, log.control_dt_s)
    entries = sorted(p for p in cache_root().iterdir() if p.is_dir())
    marks = {p: (p / "built").stat().st_mtime_ns for p in entries}
    _acados_like(ctrl, log.control_dt_s)
    assert sorted(p for p in cache_root().iterdir() if p.is_dir()) == entries
    assert {p: (p / "built").stat().st_mtime_ns for p in entries} == marks
    grid50 = rti.OcpGrid.build(ctrl.grid.times_s[-1], 50, log.control_dt_s)
    from mjquad.control.nmpc_acados import AcadosRTISolver

    AcadosRTISolver(ctrl.model, grid50, ctrl.solver.weights, shift_s=log.control_dt_s, cos_tilt_min=ctrl.solver.cos_tilt_min)
    assert len([p for p in cache_root().iterdir() if p.is_dir()]) == len(entries) + 1
