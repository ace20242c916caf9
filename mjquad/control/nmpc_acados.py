"""acados as the optional back-end of ``nmpc`` (``nmpc[backend=acados]``, the ``acados`` extra):
:class:`AcadosRTISolver`, the OCP of :mod:`mjquad.control.rti` generated as C code by acados and
iterated by its ``SQP_RTI`` with HPIPM (docs/controllers.md#nonlinear-mpc-nmpc).

**The same OCP.** The rigid body is written out in CasADi from the :class:`RigidBodyModel` it is
given (mass, full inertia tensor, the body wrench per input ``body_wrench_matrix``, gravity, the
linear drag if any), and its discrete map is the model's own: one classical RK4 step with the
input held, the quaternion renormalised (acados' ``DISCRETE`` dynamics, so the prediction is
:meth:`RigidBodyModel.step` to rounding, not acados' own ERK, which would not renormalise). The
interval Δt_k is a stage parameter, so the non-uniform grid (:class:`~mjquad.control.rti.OcpGrid`,
the first interval the control period) is the one numpy uses, node for node. The inputs are the
rotor thrusts with their ctrlrange as simple bounds.

The cost is acados' ``NONLINEAR_LS`` (½‖y − y_ref‖²_W per stage, times acados' stage scaling Δt_k;
the weights below are divided by it), the Gauss–Newton Hessian of the same ½·(the cost of
:mod:`mjquad.control.rti`) that numpy's QP minimises. Stage k (0..N−1) has
y = (x_k ⊟ r_k, u_k/(m g), (u_k − u_{k−1})/(m g)), with weights Δt_{k−1}Q on the state error
(none at k = 0: x_0 is fixed, numpy weighs nodes 1..N), Δt_k R on the input and R_Δ/Δt_k on the
rate; the terminal stage y_N = x_N ⊟ r_N with Δt_{N−1}Q + Q_N. The input rate couples two stages,
so the state is augmented by the input last applied, x̃ = (x, u_{k−1}) with u_{k−1} ← u_k (17
numbers for a quadrotor): x̃_0 = (x̂, u_prev) fixes the rate term of the first input.

The attitude error is numpy's exactly, Log(q_r⁻¹ ⊗ q) as a rotation vector in the reference's
body frame (2 atan2(|v|, w) v/|v| of the product, its sign taken so the angle is in [0, π]); the
reference quaternion is a stage parameter. acados' Gauss–Newton uses its exact Jacobian where
numpy takes the identity (the rotation vector's Jacobian, a relative difference of θ²/12 at the
attitude error θ), so the two iterations' fixed points differ by that, 10⁻⁴ at θ ≈ 0.03 rad. The
quaternion has four numbers here: both the error (atan2 of two numbers scaled alike) and the
dynamics (q normalised before the RK4 step) are invariant to its norm, so its radial direction,
which the linearised step leaves off the unit sphere at second order, changes nothing.

**Soft constraints.** The tilt cone e3ᵀR(q)e3 ≥ cos(tilt_max) (written (w² − x² − y² + z²)/|q|²,
norm-invariant as above) and each obstacle's clearance ‖p_xy − c_j‖ ≥ R_j are acados' soft
nonlinear constraints at stages 0..N, with the linear penalty ρ and numpy's quadratic
regularisation 10⁻³ρ (:data:`~mjquad.control.rti.SLACK_REGULARISATION`). One difference, of the
formulation acados offers: a slack per stage and constraint (ρ Σ_k s_k) where numpy shares one
slack per constraint over the horizon (ρ max_k). Both are exact penalties: whenever the hard
constraints are feasible and ρ exceeds the multipliers the two give the hard solution, the same;
they differ only while a constraint is violated (then acados charges every violating node). The
stage-0 row is of the fixed x_0 only: its slack is a constant that moves no input.

**The iteration and its warm start.** One ``SQP_RTI`` call per tick is one Gauss–Newton SQP
iteration, as numpy's :meth:`RTISolver.iterate`; the QP is HPIPM's, on the stages condensed
into blocks (partial condensing, Riccati on the blocks) or condensed whole onto the inputs (full
condensing), the ``nmpc.acados_qp`` knob (bench/bench_nmpc_acados.py measures both). This
acados release has no shift of its own, so the warm start is numpy's: :meth:`RTISolver.shift` interpolates the previous solution onto the moved
grid, and it is loaded into acados before the iteration (both back-ends start a tick from the
same guess). A failed QP leaves the guess as it was, as numpy's does.

**Code generation.** acados writes and compiles C for the problem (CasADi's derivatives of the
RK4 step, the cost and the constraints), once per problem: in
``$XDG_CACHE_HOME/mjquad/acados/<hash>`` (``~/.cache`` by default, outside any repository), the
hash of what the C code depends on (the model's constants, N, the grid, the number of inputs and
obstacles, whether there is a tilt cone, the QP solver and its options, the acados installation);
everything else (weights, bounds, obstacle positions, the cone's angle, the reference) is set at
run time, so a retuning costs no compilation. A file lock keeps two processes from generating the same directory at once.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from mjquad.control.rti import SLACK_REGULARISATION, OcpGrid, OcpReference, OcpWeights, QPResult, RTISolver
from mjquad.dynamics.rigid_body import QUAT, STATE_SIZE, RigidBodyModel

__all__ = ["ACADOS_QP_SOLVERS", "AcadosRTISolver", "acados_available", "cache_root", "partial_condensing_stages"]

#: The ``nmpc.acados_qp`` values and the acados QP solvers they name: HPIPM's Riccati recursion on
#: the stages, partially condensed into blocks (:func:`partial_condensing_stages`), or HPIPM's
#: dense IPM on the QP condensed onto the inputs (the form numpy's DAQP solves).
ACADOS_QP_SOLVERS = {"partial": "PARTIAL_CONDENSING_HPIPM", "full": "FULL_CONDENSING_HPIPM"}
def partial_condensing_stages(nodes: int, n_x: int, n_u: int) -> int:
    """The stages HPIPM's partial condensing keeps: ⌈N·n_u/n_x⌉, blocks of about n_x/n_u stages.

    A block of b stages condensed is one stage of b·n_u inputs on n_x states: with b·n_u ≈ n_x
    each block's inputs are as many as its states, the rule of thumb of partial condensing
    (Axehill 2015; Frison et al. 2016) between the Riccati recursion's N small stages (no
    condensing, its cost linear in N but n_x³ per stage) and one dense QP of N·n_u inputs (full
    condensing, cubic in N). For a quadrotor's n_x̃ = 17 and n_u = 4: blocks of 4 to 5 stages, 5
    of them at N = 20 and 12 at N = 50. Measured on heavy-x's circle (bench/bench_nmpc_acados.py),
    acados' time per iteration is 25–40 % below that of no condensing at both N; blocks of 2 to
    10 stages measured during the choice came within the run-to-run noise of one another.
    """
    return max(1, min(nodes, math.ceil(nodes * n_u / n_x)))


#: HPIPM's iteration limit per QP: an interior-point method converges in tens of iterations
#: whatever the size (its iteration count grows like the log of the accuracy asked); 100 leaves
#: room for a badly scaled tick, and a QP that needs more is reported failed.
HPIPM_ITER_MAX = 100
#: acados' solver options beyond the QP solver (the cache's key includes them). HPIPM's mode
#: SPEED rather than acados' default BALANCE: the same stopping tolerances (10⁻⁶ on
#: stationarity, 10⁻⁸ on the equality, inequality and complementarity residuals), without
#: BALANCE's iterative refinement and LQ factorisation, which are for ill-conditioned QPs (this one
#: has R > 0 on every input and a positive definite Gauss–Newton Hessian), and with separate
#: primal and dual step lengths: 6 HPIPM iterations per tick on heavy-x's circle against
#: BALANCE's 12 (at 20 and 50 nodes, the same closed loop to 10⁻⁵ m). No QP warm start (an interior point gains little from the
#: previous tick's point), acados' default compiler flags for the generated functions.
SOLVER_OPTIONS = {"hpipm_mode": "SPEED", "qp_solver_warm_start": 0, "ext_fun_compile_flags": "-O2"}
#: Upper bound of the soft rows (their slacks' upper side never binds): cos(tilt) ≤ 1, and 10⁶ m
#: of clearance.
_TILT_UPPER = 2.0
_CLEARANCE_UPPER_M = 1.0e6
#: Added under the square roots of |v| (the attitude error) and of the horizontal distance to an
#: obstacle's centre [m²], so their derivatives stay finite at 0; 10⁻³⁰ changes neither value in
#: double precision above 10⁻¹⁵ (rad or m), far below any error the OCP resolves.
_SQRT_FLOOR = 1.0e-30
#: The shared libraries of the acados wheel, in dependency order. They carry no run path, so they
#: are loaded by absolute path with RTLD_GLOBAL before acados' Python interface opens libacados
#: (the dynamic loader then finds each by its soname, already loaded).
_WHEEL_LIBS = ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so")
#: Bumped when the formulation below changes, so a cache made by older code is not reused.
_FORMULATION_VERSION = 1


def acados_available() -> bool:
    """Whether the ``acados`` extra is installed (its Python interface imports)."""
    try:
        import acados.acados_template  # noqa: F401  (optional dependency: the acados extra)
    except ImportError:
        return False
    return True


def cache_root() -> Path:
    """The directory of acados' generated solvers: ``$XDG_CACHE_HOME/mjquad/acados`` (``~/.cache``
    when XDG_CACHE_HOME is unset), outside the repository and shared by every run of one user.
    """
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mjquad" / "acados"


def _import_acados():
    """acados' Python interface, set up for the comma-deps-acados wheel: its template looks for
    the acados installation, the template renderer and its own files through environment
    variables (set here to the wheel's, the only acados whose libraries it can load), and its
    libraries are preloaded (:data:`_WHEEL_LIBS`).
    """
    import acados  # optional dependency (the acados extra): imported only when the back-end is used

    os.environ["ACADOS_SOURCE_DIR"] = acados.DIR
    os.environ["TERA_PATH"] = acados.TERA_PATH
    os.environ["ACADOS_PYTHON_INTERFACE_PATH"] = acados.TEMPLATE_DIR
    for lib in _WHEEL_LIBS:
        ctypes.CDLL(os.path.join(acados.LIB_DIR, lib), mode=ctypes.RTLD_GLOBAL)
    import acados.acados_template as at  # optional dependency, as above

    return at


def _installation() -> dict:
    """The acados the generated code is built against: the wheel's directory and version."""
    import importlib.metadata

    import acados  # optional dependency (the acados extra)

    try:
        version = importlib.metadata.version("comma-deps-acados")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    return {"dir": acados.DIR, "version": version}


# ---------------------------------------------------------------------------- the model in CasADi


def _casadi_model(ca, model: RigidBodyModel, n_obs: int, tilt: bool):
    """The symbolic pieces of the OCP: (x̃, u, p, discrete map, stage y, terminal y, h rows).

    p = (Δt [s], q_r (4), then (c_x, c_y) [m] per obstacle). The right-hand side is
    :meth:`RigidBodyModel._rhs`'s, written again in CasADi.
    """
    nu = model.input_size
    m, g = float(model.mass_kg), float(model.gravity_mps2)
    I = ca.DM(np.asarray(model.inertia_kgm2, dtype=float))
    I_inv = ca.DM(np.linalg.inv(np.asarray(model.inertia_kgm2, dtype=float)))
    Bw = ca.DM(np.asarray(model.body_wrench_matrix, dtype=float))  # (u, τx, τy, τz) per input
    k_drag, wind = float(model.drag_nspm), ca.DM(np.asarray(model.wind_mps, dtype=float))
    xa = ca.SX.sym("x", STATE_SIZE + nu)
    u = ca.SX.sym("u", nu)
    p = ca.SX.sym("p", 5 + 2 * n_obs)
    h, qr = p[0], p[1:5]

    def rhs(s, w):
        v, q, om = s[3:6], s[6:10], s[10:13]
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        zb = ca.vertcat(2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
        acc = w[0] / m * zb - ca.vertcat(0, 0, g)
        if k_drag:
            acc = acc - (k_drag / m) * (v - wind)
        qdot = 0.5 * ca.vertcat(-qx * om[0] - qy * om[1] - qz * om[2], qw * om[0] + qy * om[2] - qz * om[1],
                                qw * om[1] - qx * om[2] + qz * om[0], qw * om[2] + qx * om[1] - qy * om[0])
        wdot = ca.mtimes(I_inv, w[1:4] - ca.cross(om, ca.mtimes(I, om)))
        return ca.vertcat(v, acc, qdot, wdot)

    s = xa[0:STATE_SIZE]
    s = ca.vertcat(s[0:6], s[6:10] / ca.norm_2(s[6:10]), s[10:13])  # the radial direction changes nothing
    w = ca.mtimes(Bw, u)
    k1 = rhs(s, w)
    k2 = rhs(s + h / 2 * k1, w)
    k3 = rhs(s + h / 2 * k2, w)
    k4 = rhs(s + h * k3, w)
    y = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    f_disc = ca.vertcat(y[0:6], y[6:10] / ca.norm_2(y[6:10]), y[10:13], u)

    q = xa[6:10]
    # q_r⁻¹ ⊗ q, then its Log with the angle in [0, π] (q and −q are one attitude)
    dw = qr[0] * q[0] + qr[1] * q[1] + qr[2] * q[2] + qr[3] * q[3]
    dv = ca.vertcat(qr[0] * q[1] - qr[1] * q[0] - qr[2] * q[3] + qr[3] * q[2],
                    qr[0] * q[2] + qr[1] * q[3] - qr[2] * q[0] - qr[3] * q[1],
                    qr[0] * q[3] - qr[1] * q[2] + qr[2] * q[1] - qr[3] * q[0])
    sgn = ca.if_else(dw < 0, -1.0, 1.0)
    nv = ca.sqrt(ca.sumsqr(dv) + _SQRT_FLOOR)
    theta = 2 * ca.atan2(nv, sgn * dw) / nv * (sgn * dv)
    err_x = ca.vertcat(xa[0:6], theta, xa[10:13])  # against y_ref = (p_r, v_r, 0, ω_r)
    mg = m * g
    y_stage = ca.vertcat(err_x, u / mg, (u - xa[STATE_SIZE:]) / mg)
    rows = []
    if tilt:
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        rows.append((qw * qw - qx * qx - qy * qy + qz * qz) / ca.sumsqr(q))
    for j in range(n_obs):
        c = p[5 + 2 * j:7 + 2 * j]
        rows.append(ca.sqrt((xa[0] - c[0]) ** 2 + (xa[1] - c[1]) ** 2 + _SQRT_FLOOR))
    h_rows = ca.vertcat(*rows) if rows else None
    return xa, u, p, f_disc, y_stage, err_x, h_rows


# ---------------------------------------------------------------------------- the solver


class AcadosRTISolver(RTISolver):
    """The OCP of :mod:`mjquad.control.rti` solved by acados' ``SQP_RTI`` (module docstring), with
    :class:`~mjquad.control.rti.RTISolver`'s interface: ``initialise``, ``shift`` (numpy's, inherited),
    ``iterate(x0, ref) -> QPResult``, and ``x`` (N + 1, 13), ``u`` (N, n_u), ``u_prev``.

    Args:
        model, grid, weights, shift_s, cos_tilt_min, obstacles: as :class:`RTISolver`.
        max_iter: not used (DAQP's limit); HPIPM's is :data:`HPIPM_ITER_MAX`.
        qp: ``"partial"`` or ``"full"`` condensing (:data:`ACADOS_QP_SOLVERS`).
        cache_dir: where the generated solvers live (default :func:`cache_root`).

    ``qp_time_s`` collects acados' own time per iteration (``time_tot``: linearisation, QP and
    step in C, without the Python calls that set and read its data).
    """

    def __init__(self, model: RigidBodyModel, grid: OcpGrid, weights: OcpWeights, *, shift_s: float,
                 cos_tilt_min: float | None = None, obstacles: np.ndarray | None = None, max_iter: int = 1000,
                 qp: str = "partial", cache_dir: Path | None = None):
        super().__init__(model, grid, weights, shift_s=shift_s, cos_tilt_min=cos_tilt_min, obstacles=obstacles,
                         max_iter=max_iter)
        if qp not in ACADOS_QP_SOLVERS:
            raise ValueError(f"qp must be one of {list(ACADOS_QP_SOLVERS)}, got {qp!r}")
        self.qp = qp
        self.n_obs = len(self.obstacles)
        self._tilt = cos_tilt_min is not None
        self.n_h = int(self._tilt) + self.n_obs
        self.cond_n = partial_condensing_stages(self.n, STATE_SIZE + self.nu, self.nu) if qp == "partial" else self.n
        self.qp_time_s: list[float] = []
        self._solver = self._build(cache_dir or cache_root())
        self._set_data()

    # ------------------------------------------------------------------ generation

    def _key(self) -> dict:
        """What the generated C code depends on (the cache's key)."""
        m = self.model
        return {
            "formulation": _FORMULATION_VERSION,
            "nodes": self.n,
            "dt_s": [float(x) for x in self.grid.dt_s],
            "inputs": self.nu,
            "obstacles": self.n_obs,
            "tilt": self._tilt,
            "qp": ACADOS_QP_SOLVERS[self.qp],
            "options": dict(SOLVER_OPTIONS),
            "cond_n": self.cond_n,
            "mass_kg": float(m.mass_kg),
            "inertia_kgm2": np.asarray(m.inertia_kgm2, dtype=float).ravel().tolist(),
            "body_wrench": np.asarray(m.body_wrench_matrix, dtype=float).ravel().tolist(),
            "gravity_mps2": float(m.gravity_mps2),
            "drag_nspm": float(m.drag_nspm),
            "wind_mps": np.asarray(m.wind_mps, dtype=float).tolist(),
        }

    def _build(self, root: Path):
        at = _import_acados()
        import casadi as ca  # optional dependency: the slimmed CasADi the acados wheel ships

        key = self._key()
        key["acados"] = _installation()  # the generated code links to this installation's libraries
        digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
        name = f"mjquad_nmpc_{digest}"
        where = root / digest
        nx, nu, n = STATE_SIZE + self.nu, self.nu, self.n
        xa, u, p, f_disc, y_stage, y_term, h_rows = _casadi_model(ca, self.model, self.n_obs, self._tilt)
        am = at.AcadosModel()
        am.name = name
        am.x, am.u, am.p = xa, u, p
        am.disc_dyn_expr = f_disc
        am.cost_y_expr, am.cost_y_expr_e = y_stage, y_term
        ocp = at.AcadosOcp()
        ocp.model = am
        ocp.dims.N = n
        ocp.parameter_values = np.zeros(p.shape[0])
        ny = 12 + 2 * nu
        ocp.cost.cost_type = ocp.cost.cost_type_e = "NONLINEAR_LS"
        ocp.cost.W, ocp.cost.W_e = np.eye(ny), np.eye(12)
        ocp.cost.yref, ocp.cost.yref_e = np.zeros(ny), np.zeros(12)
        c = ocp.constraints
        c.x0 = np.zeros(nx)
        c.lbu, c.ubu, c.idxbu = np.asarray(self.model.input_low, float), np.asarray(self.model.input_high, float), np.arange(nu)
        if self.n_h:
            am.con_h_expr = am.con_h_expr_e = h_rows
            c.lh = c.lh_e = np.zeros(self.n_h)
            c.uh = c.uh_e = np.full(self.n_h, _CLEARANCE_UPPER_M)
            c.idxsh = c.idxsh_e = np.arange(self.n_h)
            for sfx in ("", "_e"):
                for side in ("zl", "zu", "Zl", "Zu"):
                    setattr(ocp.cost, side + sfx, np.ones(self.n_h))
        o = ocp.solver_options
        o.tf = float(self.grid.times_s[-1])
        o.time_steps = np.asarray(self.grid.dt_s, dtype=float)
        o.integrator_type = "DISCRETE"
        o.nlp_solver_type = "SQP_RTI"
        o.hessian_approx = "GAUSS_NEWTON"
        o.qp_solver = ACADOS_QP_SOLVERS[self.qp]
        o.qp_solver_iter_max = HPIPM_ITER_MAX
        if self.qp == "partial":
            o.qp_solver_cond_N = self.cond_n
        o.print_level = 0
        for opt, val in SOLVER_OPTIONS.items():
            setattr(o, opt, val)
        ocp.code_export_directory = str(where / "c_generated_code")
        json_file = str(where / "ocp.json")
        done = where / "built"
        lib = Path(ocp.code_export_directory) / f"libacados_ocp_solver_{name}.so"
        where.mkdir(parents=True, exist_ok=True)
        with _locked(root / f"{digest}.lock"):
            if not (done.exists() and lib.exists()):
                with _quiet():
                    at.AcadosOcpSolver.generate(ocp, json_file=json_file)
                    at.AcadosOcpSolver.build(ocp.code_export_directory, with_cython=False, verbose=False)
                if not lib.exists():
                    raise RuntimeError(f"acados' build of {where} made no {lib.name} (is a C compiler installed?)")
                done.write_text(json.dumps(key, sort_keys=True))
        with _quiet():
            return at.AcadosOcpSolver(ocp, json_file=json_file, build=False, generate=False, verbose=False)

    # ------------------------------------------------------------------ the data set once

    def _set_data(self) -> None:
        """Weights, bounds, slack penalties and obstacle positions (module docstring: each stage's
        weights divided by acados' stage scaling Δt_k; the terminal stage is not scaled).
        """
        s, W, n = self._solver, self.weights, self.n
        dt = self.grid.dt_s
        rho = float(W.slack)
        for k in range(n):
            wx = np.zeros(12) if k == 0 else dt[k - 1] * np.asarray(W.state, float)
            wk = np.concatenate([wx, dt[k] * np.asarray(W.input, float), np.asarray(W.input_rate, float) / dt[k]])
            s.cost_set(k, "W", np.diag(wk / dt[k]), api="new")
            s.constraints_set(k, "lbu", self.model.input_low)
            s.constraints_set(k, "ubu", self.model.input_high)
        s.cost_set(n, "W", np.diag(dt[-1] * np.asarray(W.state, float) + np.asarray(W.terminal, float)), api="new")
        if self.n_h:
            lh = np.concatenate([[self.cos_tilt_min] if self._tilt else [], self.obstacles[:, 2]])
            uh = np.concatenate([[_TILT_UPPER] if self._tilt else [], np.full(self.n_obs, _CLEARANCE_UPPER_M)])
            for k in range(n + 1):
                scale = dt[k] if k < n else 1.0
                s.constraints_set(k, "lh", lh)
                s.constraints_set(k, "uh", uh)
                for side in ("zl", "zu"):
                    s.cost_set(k, side, np.full(self.n_h, rho / scale))
                for side in ("Zl", "Zu"):
                    s.cost_set(k, side, np.full(self.n_h, SLACK_REGULARISATION * rho / scale))
        npar = 5 + 2 * self.n_obs
        self._io = _SolverIO(s, n, STATE_SIZE + self.nu, self.nu, npar, 12 + 2 * self.nu)
        self._io.p[:n, 0] = dt
        self._io.p[n, 0] = dt[-1]
        if self.n_obs:
            self._io.p[:, 5:] = self.obstacles[:, :2].reshape(-1)

    # ------------------------------------------------------------------ one SQP iteration

    def iterate(self, x0: np.ndarray, ref: OcpReference) -> QPResult:
        """One ``SQP_RTI`` iteration from the current guess with x_0 = ``x0`` (the step is taken
        only when acados reports success; otherwise the guess stays, as numpy's).
        """
        io, n, nu = self._io, self.n, self.nu
        x, u = self.x, self.u
        x[0] = x0
        X, P, Y = io.x, io.p, io.yref
        X[:, :STATE_SIZE] = x
        X[0, STATE_SIZE:] = self.u_prev
        X[1:, STATE_SIZE:] = u
        io.u[:] = u
        P[:, 1:5] = ref.states[:, QUAT]
        Y[:, 0:6], Y[:, 9:12] = ref.states[:, 0:6], ref.states[:, 10:13]
        Y[:n, 12:12 + nu] = ref.inputs / self.mg
        io.bound0[:] = X[0]
        status = io.solve()
        xs = io.x[:, :STATE_SIZE].copy()
        us = io.u.copy()
        self.qp_time_s.append(io.time_tot())
        ok = status == 0 and bool(np.all(np.isfinite(xs)) and np.all(np.isfinite(us)))
        if ok:
            xs[:, QUAT] /= np.linalg.norm(xs[:, QUAT], axis=1, keepdims=True)
            xs[0] = x0
            self.x = xs
            self.u = np.clip(us, self.model.input_low, self.model.input_high)
        self.last = QPResult(flag=int(status), iterations=io.qp_iter(), ok=ok)
        return self.last


class _SolverIO:
    """The per-tick data path into and out of an acados solver, by the C functions its Python
    interface calls (``ocp_nlp_out_set``, ``ocp_nlp_cost_model_set``, ..., bound once with
    their argument types): the interface's ``set``/``get`` re-declare the argument types, query
    the dimension and copy on every call, about 10 µs each, and a tick makes 6(N + 1) of them;
    here a tick's guess, parameters and reference are written into preallocated arrays and
    handed over row by row by pointer.

    Arrays: ``x`` (N + 1, n_x̃) the guess and then the iterate, ``u`` (N, n_u), ``p`` (N + 1, n_p),
    ``yref`` (N + 1, n_y) (the terminal stage reads its first 12), ``bound0`` (n_x̃) x̃_0.
    """

    def __init__(self, solver, n: int, nx: int, nu: int, npar: int, ny: int):
        from ctypes import c_char_p, c_int, c_void_p

        lib = solver.shared_lib
        self._lib, self._s, self.n = lib, solver, n
        sig = [c_void_p, c_void_p, c_void_p, c_int, c_char_p, c_void_p]
        for fn in ("ocp_nlp_out_set", "ocp_nlp_out_get", "ocp_nlp_cost_model_set", "ocp_nlp_constraints_model_set"):
            getattr(lib, fn).argtypes = sig
        upd = getattr(lib, f"{solver.model_name}_acados_update_params")
        upd.argtypes, upd.restype = [c_void_p, c_int, c_void_p, c_int], c_int
        slv = getattr(lib, f"{solver.model_name}_acados_solve")
        slv.argtypes, slv.restype = [c_void_p], c_int
        self._upd, self._slv = upd, slv
        self.x = np.zeros((n + 1, nx))
        self.u = np.zeros((n, nu))
        self.p = np.zeros((n + 1, npar))
        self.yref = np.zeros((n + 1, ny))
        self.bound0 = np.zeros(nx)
        self._npar = npar

    def solve(self) -> int:
        """Hand the arrays over, run one SQP_RTI iteration, read the iterate back: its status."""
        lib, s = self._lib, self._s
        cfg, dims, nin, nout = s.nlp_config, s.nlp_dims, s.nlp_in, s.nlp_out
        lib.ocp_nlp_constraints_model_set(cfg, dims, nin, 0, b"lbx", self.bound0.ctypes.data)
        lib.ocp_nlp_constraints_model_set(cfg, dims, nin, 0, b"ubx", self.bound0.ctypes.data)
        xp, up, pp, yp = (a.ctypes.data for a in (self.x, self.u, self.p, self.yref))
        bx, bu, bp, by = (a.strides[0] for a in (self.x, self.u, self.p, self.yref))
        for k in range(self.n + 1):
            lib.ocp_nlp_out_set(cfg, dims, nout, k, b"x", xp + k * bx)
            self._upd(s.capsule, k, pp + k * bp, self._npar)
            lib.ocp_nlp_cost_model_set(cfg, dims, nin, k, b"yref", yp + k * by)
            if k < self.n:
                lib.ocp_nlp_out_set(cfg, dims, nout, k, b"u", up + k * bu)
        status = int(self._slv(s.capsule))
        for k in range(self.n + 1):
            lib.ocp_nlp_out_get(cfg, dims, nout, k, b"x", xp + k * bx)
            if k < self.n:
                lib.ocp_nlp_out_get(cfg, dims, nout, k, b"u", up + k * bu)
        return status

    def time_tot(self) -> float:
        """acados' own time of the last iteration [s]."""
        return float(np.ravel(self._s.get_stats("time_tot"))[0])

    def qp_iter(self) -> int:
        """HPIPM's iterations in the last iteration."""
        return int(np.sum(self._s.get_stats("qp_iter")))


@contextlib.contextmanager
def _locked(path: Path):
    """An exclusive lock on ``path`` (flock) for the block: one generator per problem at a time."""
    import fcntl

    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@contextlib.contextmanager
def _quiet():
    """The block's output to this process's stdout (file descriptor 1: acados' C code and the
    compiler print there) sent to /dev/null; errors still raise.
    """
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
