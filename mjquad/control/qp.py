"""The QP solvers of the condensed MPC: their settings (:class:`SolverSettings`), and one adapter
each, set up once and updated per tick: DAQP (a dual active-set method on the least-distance form,
hot-started; the default) and OSQP (ADMM, warm-started). Each maps its solver's status onto the
MPC's acceptance rule (see :mod:`mjquad.control.mpc_core`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import daqp
import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from mjquad.errors import ConfigError

__all__ = [
    "OSQP_INFTY",
    "QP_SOLVERS",
    "SolverSettings",
]

#: DAQP's constraint flags (constants.h): in the working set, and there at the lower bound.
_DAQP_ACTIVE, _DAQP_LOWER = 1, 2

#: OSQP statuses whose x may be used after checking it (finite, constraints hold).
_USABLE = {
    osqp.SolverStatus.OSQP_SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
    osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED,
}


_STATUS_NAMES = {int(s): s.name.removeprefix("OSQP_").lower() for s in osqp.SolverStatus}


_SIGINT = int(osqp.SolverStatus.OSQP_SIGINT)


#: OSQP's "infinite" bound (OSQP_INFTY in osqp 1.x); DAQP's (DAQP_INF) is the same.
OSQP_INFTY = 1e30


#: The QP solvers of the constrained steps (``SolverSettings.qp_solver``).
QP_SOLVERS = ("daqp", "osqp")


#: DAQP's exit flags (its constants.h) as status names in the style of OSQP's.
_DAQP_STATUS = {
    1: "solved",
    2: "solved_soft",
    -1: "primal_infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "max_iter_reached",
    -5: "non_convex",
    -6: "overdetermined_initial",
    -7: "time_limit_reached",
}


#: DAQP exit flags whose x may be used after checking it (finite, constraints hold): in a dual
#: active-set method an iterate that is primal feasible is optimal, so an iteration or time
#: limit with a feasible x is as good as solved (the acceptance test checks feasibility).
_DAQP_USABLE = {1, 2, -4, -7}


#: Signs that turn (l − A·z, u − A·z), the rows of a (2, n_rows) array, into the violations
#: (l − A·z, A·z − u) [-].
_LOWER_UPPER_SIGN = np.array([[1.0], [-1.0]])


#: Status names of a solve that ran out of its budget (counted as ``qp_overruns``).
_OVERRUN = {"max_iter_reached", "time_limit_reached"}


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """QP solver settings, the per-tick budget, and the acceptance test of the answers.

    Attributes:
        qp_solver: the solver of the constrained steps. ``daqp`` (the default): DAQP's dual
            active-set method on the QP in least-distance form (see :class:`_DAQP`), set up once
            and hot-started from the previous step's active set: exact up to its feasibility
            tolerance, with a few active-set changes per step when the active set moves slowly
            (timings: ``bench/bench_qp.py``, ``bench/bench_mpc.py``). ``osqp``: OSQP's ADMM, set up once and
            warm-started. A composer's extra variable without a quadratic weight makes the
            Hessian singular; that core uses OSQP whatever this says.
        budget_fraction: the per-solve wall-clock budget as a fraction of the MPC's sampling
            period (``model.dt_s``, the period it is called at: the control period for the
            position MPC, the physics step for the attitude MPC) [-], in (0, 1]; None: no time
            budget. 0.5 leaves the other half of the period to the rest of the tick (the
            simulator, the inner loop, the other vehicles): 10 ms at 50 Hz. A solve that reaches
            it ends with status ``time_limit_reached`` and goes through the same acceptance test
            as any other answer (finite, every row within ``violation_tol``), and down the
            fallback ladder if it fails; either way it is counted (``qp_overruns``). A
            flight is bit-identical across runs as long as no solve reaches the budget (the
            iteration limit is deterministic, the clock is not); ``qp_overruns`` in the
            statistics says whether one did. DAQP (0.11) reads the clock every 32 iterations
            (a 1 ns budget ends a solve at iteration 32; one of 10 iterations completes), so
            its hot-started solves of a few iterations cannot overrun by time at all.
        eps_abs: OSQP absolute tolerance, and DAQP's primal feasibility tolerance (in the units
            of the constraint rows: rad, N, m).
        eps_rel: OSQP relative tolerance [-].
        max_iter: iteration limit per solve (both solvers; a DAQP iteration adds or removes one
            constraint of the active set, an OSQP iteration is one ADMM step).
        time_limit_s: the per-solve time budget [s], overriding ``budget_fraction``; None: from
            ``budget_fraction``.
        check_termination: OSQP checks convergence every this many iterations (OSQP's own
            default is 25, which makes every solve take at least 25 iterations; a warm-started
            MPC step usually needs fewer).
        polishing: let OSQP polish its solution (an extra linear solve on the active set).
        violation_tol: largest constraint violation [units of the row] an accepted OSQP
            solution may have (1e-4 rad = 0.006°; with eps = 1e-6 a solved answer is far
            inside it). The unconstrained shortcut is checked exactly (no tolerance).
        max_shift: how many consecutive failed ticks the shifted previous plan may cover before
            the safe input is used; None means Hu − 1 (the plan's own moves).
        warm_start: ``previous``: start OSQP from its own last iterate (its built-in warm
            start), DAQP from its own last working set (whose factor it keeps: no
            refactorisation); ``shifted``: from the last plan shifted by one step (OSQP: primal
            and dual; DAQP: the active set, each row taking the state of the row one step later
            in the last problem, refactored at the start of the solve). On the square OSQP
            needed fewer iterations with the former (22 against 28 per solve).
        shortcut: skip the QP solver when the unconstrained solution satisfies every
            constraint (it is then the QP's solution); False sends every constrained step to the
            solver (for tests and benchmarks).
        fast_path: call the OSQP extension object's ``update_data_vec``/``solve`` directly
            each step instead of the ``osqp.OSQP`` wrapper methods, whose per-call Python work
            (bound clamping, derivative cache, building a namespace of ~20 info fields) costs
            tens of µs, as much as the solve itself on this problem size. The wrapper is still
            used for setup and matrix updates; without the extension attributes (another osqp
            version) the wrapper is used throughout.
    """

    qp_solver: str = "daqp"
    budget_fraction: float | None = 0.5
    eps_abs: float = 1e-6
    eps_rel: float = 1e-6
    max_iter: int = 4000
    time_limit_s: float | None = None
    check_termination: int = 5
    polishing: bool = False
    violation_tol: float = 1e-4
    max_shift: int | None = None
    warm_start: str = "previous"
    fast_path: bool = True
    shortcut: bool = True

    def __post_init__(self) -> None:
        for name in ("eps_abs", "eps_rel", "violation_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigError(f"SolverSettings.{name}", f"expected a positive number, got {v!r}")
        for name in ("max_iter", "check_termination"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"SolverSettings.{name}", f"expected a positive integer, got {v!r}")
        if self.time_limit_s is not None and not (np.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ConfigError("SolverSettings.time_limit_s", f"expected a positive number of seconds or None, got {self.time_limit_s!r}")
        if self.qp_solver not in QP_SOLVERS:
            expected = ", ".join(map(repr, QP_SOLVERS))
            raise ConfigError("SolverSettings.qp_solver", f"expected one of {expected}, got {self.qp_solver!r}")
        b = self.budget_fraction
        is_number = isinstance(b, (int, float)) and not isinstance(b, bool)
        if b is not None and not (is_number and math.isfinite(b) and 0.0 < b <= 1.0):
            raise ConfigError("SolverSettings.budget_fraction",
                              f"expected a fraction of the sampling period in (0, 1] or None, got {b!r}")
        if self.warm_start not in ("shifted", "previous"):
            raise ConfigError("SolverSettings.warm_start", f"expected 'shifted' or 'previous', got {self.warm_start!r}")
        if self.max_shift is not None and (isinstance(self.max_shift, bool) or not isinstance(self.max_shift, int) or self.max_shift < 0):
            raise ConfigError("SolverSettings.max_shift", f"expected a non-negative integer or None, got {self.max_shift!r}")

    def time_budget_s(self, period_s: float | None) -> float | None:
        """The per-solve time budget [s] for an MPC sampled at ``period_s`` (None: none)."""
        if self.time_limit_s is not None:
            return float(self.time_limit_s)
        if self.budget_fraction is None or period_s is None:
            return None
        return float(self.budget_fraction) * float(period_s)

    def osqp_kwargs(self, period_s: float | None = None) -> dict[str, Any]:
        kw: dict[str, Any] = dict(
            verbose=False,
            eps_abs=float(self.eps_abs),
            eps_rel=float(self.eps_rel),
            max_iter=int(self.max_iter),
            check_termination=int(self.check_termination),
            polishing=bool(self.polishing),
            warm_starting=True,
        )
        budget = self.time_budget_s(period_s)
        if budget is not None:
            kw["time_limit"] = budget
        return kw


def _positive_int(v, field: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ConfigError(field, f"expected a positive integer, got {v!r}")
    return int(v)


class _OSQP:
    """An OSQP problem set up once; the per-step calls go through the fastest safe route.

    Args:
        P: upper-triangular CSC cost matrix.
        A: CSC constraint matrix.
        l, u: initial bounds (±OSQP_INFTY for none).
        settings: :class:`SolverSettings`.
    """

    _EXT_API = ("update_data_vec", "solve", "info", "solution", "warm_start")

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray, settings: SolverSettings,
                 period_s: float | None = None):
        self.wrapper = osqp.OSQP()
        self.wrapper.setup(P, np.zeros(P.shape[0]), A, l, u, **settings.osqp_kwargs(period_s))
        ext = getattr(self.wrapper, "_solver", None)
        self.ext = ext if settings.fast_path and all(hasattr(ext, a) for a in self._EXT_API) else None

    def update_vectors(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
        """New q, l, u (same lengths as at setup: the caller guarantees it)."""
        if self.ext is not None:
            if self.ext.update_data_vec(q=q, l=l, u=u):
                raise RuntimeError("OSQP rejected the vector update")
        else:
            self.wrapper.update(q=q, l=l, u=u)

    def update_A(self, values: np.ndarray, idx: np.ndarray) -> None:
        """New values of A's entries ``idx`` (CSC data order); OSQP refactors its KKT matrix."""
        self.wrapper.update(Ax=values, Ax_idx=idx)

    def warm_start(self, x: np.ndarray, y: np.ndarray | None) -> None:
        if self.ext is not None:
            self.ext.warm_start(x, y)
        else:
            self.wrapper.warm_start(x=x, y=y)

    def solve(self) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(status value, iterations, x copy, y copy)."""
        if self.ext is not None:
            self.ext.solve()
            info = self.ext.info
            sol = self.ext.solution
            return int(info.status_val), int(info.iter), sol.x, sol.y
        r = self.wrapper.solve(raise_error=False)
        return int(r.info.status_val), int(r.info.iter), np.array(r.x), np.array(r.y)


class _DAQP:
    """A DAQP workspace for the QP min ½zᵀPz + qᵀz, l ≤ A·z ≤ u, in least-distance form.

    With P = LᵀL (L upper triangular, from the least-squares factor: no factorisation here)
    and z* = −P⁻¹q the unconstrained minimiser (which the core has already computed), the
    substitution z = z* + L⁻¹w turns the QP into the least-distance problem

        min ½‖w‖²   s.t.   l − A·z* ≤ M·w ≤ u − A·z*,   M = A·L⁻¹,

    whose cost matrix is the identity and has no linear term. M is formed once (and its extra
    rows when their values change); each step only the bounds move, and A·z* is the product
    the core's shortcut test computes anyway. DAQP keeps its working set between solves, so
    each solve starts from the previous step's active set (hot start); after a failed solve
    the working set is cleared so that a bad one is not carried on.

    Args:
        L: (n_z, n_z) upper-triangular factor of P (P = LᵀL), non-singular.
        A: (n_rows, n_z) constraint matrix (dense).
        l, u: initial bounds (±OSQP_INFTY for none).
        settings: :class:`SolverSettings`.
        period_s: the MPC's sampling period [s], for the time budget.
    """

    def __init__(self, L: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray, settings: SolverSettings,
                 period_s: float | None = None):
        self.L = np.asfortranarray(L)
        self._trtrs = scipy.linalg.get_lapack_funcs("trtrs", (self.L,))
        n_z, n_rows = L.shape[0], A.shape[0]
        self.M = np.ascontiguousarray(self.linv_rows(A))
        self._sense0 = np.zeros(n_rows, dtype=np.intc)
        self._blu = np.empty((2, n_rows))  # this step's bounds on M·w, lower and upper (DAQP copies them)
        self.model = daqp.Model()
        flag, _ = self.model.setup(np.eye(n_z), None, self.M, np.array(u, dtype=float), np.array(l, dtype=float))
        if flag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {flag}")
        budget = settings.time_budget_s(period_s)
        self.model.settings = {
            "primal_tol": float(settings.eps_abs),
            "iter_limit": int(settings.max_iter),
            "time_limit": 0.0 if budget is None else budget,  # 0: none
        }

    def linv_rows(self, A: np.ndarray) -> np.ndarray:
        """A·L⁻¹ (one triangular solve with Lᵀ on Aᵀ; nothing is inverted)."""
        if A.shape[0] == 0:
            return np.zeros((0, self.L.shape[0]))
        X, info = self._trtrs(self.L, np.asfortranarray(A.T), trans=1)
        if info != 0:
            raise RuntimeError("singular least-squares factor")
        return X.T

    def update_rows(self, rows: slice, values: np.ndarray) -> None:
        """New values of the constraint rows ``rows`` (A's entries, in z)."""
        self.M[rows] = self.linv_rows(values)
        self.model.update(A=self.M)

    def solve(self, z_star: np.ndarray, Az: np.ndarray, lu: np.ndarray) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(exit flag, iterations, z, multipliers) from the unconstrained minimiser z*, A·z* and the
        bounds ``lu`` = (l, u) as the rows of one (2, n_rows) array.
        """
        m = self.model
        b = np.subtract(lu, Az, out=self._blu)
        m.update(bupper=b[1], blower=b[0])
        w, _, flag, info = m.solve()
        # a non-finite w gives a non-finite z (L is fixed and non-singular), which the caller's
        # acceptance test rejects
        dz, _ = self._trtrs(self.L, w)
        return int(flag), int(info["iterations"]), z_star + dz, info["lam"]

    def clear_working_set(self) -> None:
        """Start the next solve from the empty active set (after a failure)."""
        self.model.update(sense=self._sense0)

    def set_working_set(self, lam: np.ndarray, src: np.ndarray) -> None:
        """Start the next solve from the active set of multipliers ``lam`` moved to rows ``src``.

        Row r starts active when the row it inherits from, ``src[r]`` (−1: none), had a non-zero
        multiplier: at its upper bound for λ > 0, at its lower bound for λ < 0 (DAQP's sign).
        The working set's factor is then rebuilt at the start of the solve.
        """
        sh = np.where(src >= 0, lam[np.maximum(src, 0)], 0.0)
        sense = np.zeros(len(sh), dtype=np.intc)
        sense[sh > 0.0] = _DAQP_ACTIVE
        sense[sh < 0.0] = _DAQP_ACTIVE | _DAQP_LOWER
        self.model.update(sense=sense)
