"""The generic linear MPC (docs/controllers.md#linear-mpc; thesis §4–§6): prediction, cost, constraints, two solution paths.

Model x(k+1) = A·x(k) + B·u(k), y = C·x, with n states, m inputs, p outputs. The decision
variable is ΔU(k) = (Δu(k|k), …, Δu(k+Hu−1|k)) (Δu(k+i|k) = 0 for i ≥ Hu).

**Prediction** (thesis §5.6). With S_i = Σ_{l<i} A^l·B (S_0 = 0, S_{i+1} = A·S_i + B, no powers
and no inverses), the predicted states over i = 1…Hp are

    X = Ψ·x(k) + Υ·u(k−1) + Θ·ΔU(k),   Ψ_i = A^i,  Υ_i = S_i,  Θ_{i,j} = S_{i−j} (j < min(i, Hu)),

so Θ is block lower-triangular. The cost outputs are Y = blockdiag(C)·X over i = Hw…Hp.

**Cost** (thesis §4.4). V(k) = Σ_{i=Hw}^{Hp} ‖ŷ(k+i|k) − r(k+i|k)‖²_{Q(i)} + Σ_{i=0}^{Hu−1} ‖Δû(k+i|k)‖²_{R(i)}.
With ε = T − Ψ_y·x − Υ_y·u(k−1) and S_Qᵀ S_Q = Q, S_Rᵀ S_R = R (square roots from an
eigendecomposition, so Q, R ≥ 0 suffice) it is V = ‖M·ΔU − b‖², M = [S_Q·Θ_y; S_R],
b = [S_Q·ε; 0] (thesis §6.1).

**Constraints** (thesis §4.5–4.7), any of them optional, per step or constant, all turned into
rows on ΔU:

- slew  Δu_min(i) ≤ Δu(k+i|k) ≤ Δu_max(i), i = 0…Hu−1: identity rows;
- range u_min(i) ≤ u(k−1) + Σ_{j≤i} Δu(k+j|k) ≤ u_max(i), i = 0…Hu−1 (u is constant after
  Hu, so this covers the whole horizon): block lower-triangular rows of identities;
- output y_min(i) ≤ C_c·x̂(k+i|k) ≤ y_max(i), i = 1…Hp: rows of C_c·Θ, bounds shifted by the
  free response C_c·(Ψ·x + Υ·u(k−1)).

Only components with a finite bound get a row.

**Two solution paths.**

- Unconstrained: min ‖M·ΔU − b‖² by QR. M = Q₁·R₁ is factored once at construction;
  each step computes c = Q₁ᵀ·b (b is zero below S_Q·ε, so only Q₁'s top block is used) and
  solves R₁·ΔU = c by back substitution. H = MᵀM is never inverted (its condition number is
  the square of M's). c is linear in the step's data, c = K_T·T + K_xu·(x, u(k−1)); K_T, the
  reference's block, is most of K (Hp·p of its columns against n + m), so where it is large
  (:data:`REUSE_MIN_ENTRIES`) its product is kept and reused while T is the same as at the last
  step (a set-point, a waypoint held over the whole preview): such a step costs an
  (Hu·m) × (n + m) product and the back substitution. A smaller K is applied whole each step.
- Constrained: the same cost as the QP ½zᵀPz + qᵀz, P = 2·MᵀM, q = −2·Mᵀb, set up once and
  updated each step (``SolverSettings.qp_solver``). By default DAQP, a dual active-set method,
  on the QP's least-distance form: with L = √2·R₁ (P = LᵀL, the factor above) and z* the
  unconstrained minimiser, z = z* + L⁻¹w gives min ½‖w‖² s.t. l − A z* ≤ A L⁻¹ w ≤ u − A z*,
  so per step only the bounds change (A z* is what the shortcut test computes anyway), and
  each solve starts from the previous step's active set (hot start). Or OSQP (ADMM), P
  upper-triangular CSC, A CSC, updated with the new q, l, u, warm-started. If the
  unconstrained solution satisfies every constraint it *is* the QP's solution (it minimises a
  relaxation and is feasible), so the solver is skipped: the common case costs two small
  matrix-vector products and a triangular solve.

**Bounded ticks.** Each solve has an iteration limit (``max_iter``) and a wall-clock budget,
a fraction of the MPC's sampling period (``budget_fraction`` × ``model.dt_s``: 10 ms of a
20 ms control period by default). A solve that reaches either is an *overrun* (counted as
``qp_overruns``); its answer is judged like any other (below), and falls back if it fails.

**Failures never raise mid-flight.** The solver's answer is accepted when its status is solved,
or solved-inaccurate / max-iterations / time-limit with a finite x that satisfies every
constraint within ``SolverSettings.violation_tol`` (the largest accepted violation is reported
as ``max_qp_violation``); a solved status with a non-finite or infeasible x is
rejected too (for an infeasible problem OSQP still returns a finite x, which means nothing). Otherwise the controller
falls back to the shifted previous plan (the input the last good plan scheduled for this tick)
for up to Hu − 1 ticks, then to the safe input ``u_safe`` (hover). Every fallback is counted
(:meth:`LinearMPC.stats`) and logged (logger ``mjquad.mpc``: the first
:data:`FALLBACK_WARNINGS` of a flight at WARNING level, the rest at DEBUG, so that a flight
that fails at every tick does not flood the terminal). An OSQP SIGINT becomes a
KeyboardInterrupt, so the simulator ends the run as interrupted.

**Extensions** (:class:`ExtraSpec`, used by the obstacle MPC). A composer may add, without
changing the QP's sparsity:

- extra decision variables s (slacks) with a fixed diagonal quadratic weight and box bounds;
- a linear cost term on ΔU and on s, given each step;
- a fixed number of extra constraint rows lo ≤ E_Δ·ΔU + E_s·s ≤ hi whose non-zero *pattern* is
  declared once and whose values and bounds are given each step.

The unconstrained shortcut stays exact with them: the cost is separable between ΔU and s, so
the relaxation's minimiser is the least-squares ΔU (with the linear term folded in by two
triangular solves) and each s at the minimiser of its own weight over its box. New row values
reach OSQP (one KKT refactorisation) only on the steps that actually call it.

How a composer uses it (e.g. softened half-planes n_jᵀ·p̂(k+j|k) ≥ d_j − s_j for an obstacle):

1. build ``LinearMPC(..., extra=ExtraSpec(n_vars, weight, lower, upper, pattern_du, pattern_s))``
   once, with the pattern of every row it will ever use (e.g. the x, y columns of Θ for row j);
2. each step, linearise about ``predict(x, u_prev, shifted_plan())`` (the last plan continued),
   and pass ``solve(x, u_prev, ref, ExtraStep(q_du=…, rows_du=…, rows_s=…, lower=…, upper=…))``;
   the rows in ΔU of a predicted position are rows of ``Theta`` (see ``Psi``/``Upsilon`` for
   its free response), so a half-plane on p̂(k+j|k) is ``n_jᵀ·Θ_pos,j`` with bound
   ``d_j − n_jᵀ·(Ψ x + Υ u)_pos,j``;
3. ``Solution.s`` holds the slacks; ``stats()`` counts steps per path.

Stacked predictions mind the thesis' warning about large powers of A: Ψ, Υ, Θ are built by the
recursions above (never A^i by exponentiation, never an inverse), and the least-squares problem
is solved from M's QR factor, whose accuracy depends on cond(M), not on cond(H) = cond(M)².
"""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from mjquad.control.linear_model import LinearModel
from mjquad.control.qp import (
    _DAQP,
    _DAQP_STATUS,
    _DAQP_USABLE,
    _LOWER_UPPER_SIGN,
    _OSQP,
    _OVERRUN,
    _SIGINT,
    _STATUS_NAMES,
    _USABLE,
    OSQP_INFTY,
    SolverSettings,
    _positive_int,
)
from mjquad.errors import ConfigError

__all__ = [
    "SOURCE_UNCONSTRAINED",
    "SOURCE_QP",
    "SOURCE_SHIFTED",
    "SOURCE_SAFE",
    "FALLBACK_WARNINGS",
    "REUSE_MIN_ENTRIES",
    "RANK_RTOL",
    "PSD_RTOL",
    "ExtraSpec",
    "ExtraStep",
    "Solution",
    "all_true",
    "any_true",
    "min_of",
    "max_of",
    "LinearMPC",
]

log = logging.getLogger("mjquad.mpc")


#: Where a step's applied input came from.
SOURCE_UNCONSTRAINED = "unconstrained"  # least squares; every constraint inactive


SOURCE_QP = "qp"  # OSQP's accepted solution


SOURCE_SHIFTED = "shifted"  # fallback: the last good plan, shifted


SOURCE_SAFE = "safe"  # fallback: the safe (hover) input


#: Fallbacks logged at WARNING level per flight; the rest at DEBUG (all are counted).
FALLBACK_WARNINGS = 10




#: Entries of the reference block K_T (Hu·m × (Hp − Hw + 1)·p) from which its product K_T·T is
#: kept and reused while T is unchanged [-]. Reusing costs a comparison of T with the last one and
#: a second product call (a few µs of numpy calls), which a product of fewer multiply-adds does not
#: repay; measured here, a 15 × 300 block (the position MPC) is faster whole, 200 × 800 (the
#: 12-state hover MPC at N = 50) about 4× faster reused (``bench/bench_qp.py``).
REUSE_MIN_ENTRIES = 20_000


#: Relative tolerance of the rank check on the least-squares factor R₁.
RANK_RTOL = 1e-12


#: Tolerance of the symmetry and positive-semidefiniteness checks on Q and R (relative).
PSD_RTOL = 1e-10


@dataclasses.dataclass(frozen=True)
class ExtraSpec:
    """Extra decision variables and constraint rows a composer adds (fixed structure).

    Attributes:
        n_vars: number of extra variables s (e.g. slacks), ≥ 0.
        weight: (n_vars,) diagonal quadratic weight w ≥ 0: the cost gains Σ w_j·s_j².
        lower, upper: (n_vars,) box on s (±inf allowed; a finite side becomes a row).
        pattern_du: (n_rows, Hu·m) bool, where the extra rows may have non-zeros in ΔU.
        pattern_s: (n_rows, n_vars) bool, where they may have non-zeros in s.
    """

    n_vars: int
    weight: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    pattern_du: np.ndarray
    pattern_s: np.ndarray

    @property
    def n_rows(self) -> int:
        return int(np.asarray(self.pattern_du).shape[0])


@dataclasses.dataclass
class ExtraStep:
    """One step's values for an :class:`ExtraSpec`.

    Linear costs and bounds hold for this step only (None: zero cost, no bound, so a row
    without bounds is inactive); the row values persist until given again (None keeps the
    previous values, initially zero), because changing them makes OSQP refactor its KKT matrix.
    A step without an ExtraStep is the same as ``ExtraStep()``.

    Attributes:
        q_du: (Hu·m,) linear cost on ΔU (added to V), in cost units per input unit.
        q_s: (n_vars,) linear cost on s.
        rows_du: (n_rows, Hu·m) values of the extra rows in ΔU (a non-zero outside the
            declared pattern is an error).
        rows_s: (n_rows, n_vars) values in s (same rule).
        lower, upper: (n_rows,) bounds of the extra rows (±inf allowed).
    """

    q_du: np.ndarray | None = None
    q_s: np.ndarray | None = None
    rows_du: np.ndarray | None = None
    rows_s: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None


@dataclasses.dataclass
class Solution:
    """The outcome of one :meth:`LinearMPC.solve`.

    Attributes:
        u: (m,) input to apply at this tick, u(k) = u(k−1) + Δu(k|k) with the first move
            clipped into its slew and range boxes (OSQP meets them only to its tolerance), or
            the fallback's input.
        du: (Hu, m) the planned moves as solved (for a fallback: the applied move, then zeros).
        s: (n_vars,) the extra variables (empty without :class:`ExtraSpec`).
        source: one of ``unconstrained``, ``qp``, ``shifted``, ``safe``.
        status: OSQP's status name (``solved``, ``max_iter_reached``, …) or ``shortcut``.
        iterations: OSQP iterations (0 on the shortcut).
    """

    u: np.ndarray
    du: np.ndarray
    s: np.ndarray
    source: str
    status: str
    iterations: int = 0

    @property
    def fallback(self) -> bool:
        return self.source in (SOURCE_SHIFTED, SOURCE_SAFE)


# Products of the per-step paths are ndarray.dot: the same BLAS call (and the same bits) as the @
# operator, without the matmul ufunc's dispatch, which costs as much again on these small sizes.
# Reductions of the per-step paths. ndarray.all/any/min/max go through numpy's Python-level
# reduction wrapper, several times the cost of the ufunc that made their small argument; these
# give the same answers (a NaN compares false in a mask, and argmin/argmax point at the first NaN
# as min/max return it) through count_nonzero and argmin/argmax.
def all_true(mask: np.ndarray) -> bool:
    """``mask.all()`` for a boolean array."""
    return bool(np.count_nonzero(mask) == mask.size)


def any_true(mask: np.ndarray) -> bool:
    """``mask.any()`` for a boolean array."""
    return bool(np.count_nonzero(mask) > 0)


def min_of(a: np.ndarray) -> float:
    """``float(a.min())`` for a non-empty real array (NaN if it holds one)."""
    return float(a[a.argmin()])


def max_of(a: np.ndarray) -> float:
    """``float(a.max())`` for a non-empty real array (NaN if it holds one)."""
    return float(a[a.argmax()])


def _psd_sqrt(M: np.ndarray, field: str) -> np.ndarray:
    """S with SᵀS = M for a symmetric positive-semidefinite M (ConfigError otherwise)."""
    if not np.isfinite(M).all():
        raise ConfigError(field, "expected finite entries")
    scale = max(1.0, float(np.abs(M).max()))
    if np.abs(M - M.T).max() > PSD_RTOL * scale:
        raise ConfigError(field, "expected a symmetric matrix")
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    if lam.min() < -PSD_RTOL * scale:
        raise ConfigError(field, f"expected a positive semidefinite matrix, smallest eigenvalue {lam.min():.3g}")
    return np.sqrt(np.clip(lam, 0.0, None))[:, None] * V.T


def _weights(W, count: int, size: int, field: str) -> np.ndarray:
    """A weight given as (size, size), a (size,) diagonal, a scalar, or (count, size, size)."""
    W = np.asarray(W, dtype=float)
    if W.ndim == 0:
        W = np.eye(size) * float(W)
    elif W.ndim == 1:
        if W.shape != (size,):
            raise ConfigError(field, f"expected a diagonal of length {size}, got shape {W.shape}")
        W = np.diag(W)
    if W.ndim == 2:
        if W.shape != (size, size):
            raise ConfigError(field, f"expected shape ({size}, {size}) or ({count}, {size}, {size}), got {W.shape}")
        W = np.broadcast_to(W, (count, size, size))
    if W.shape != (count, size, size):
        raise ConfigError(field, f"expected shape ({size}, {size}) or ({count}, {size}, {size}), got {W.shape}")
    return np.array(W)


def _bounds(lo, hi, count: int, size: int, field: str) -> tuple[np.ndarray, np.ndarray]:
    """Lower/upper bounds given as None, scalars, (size,) or (count, size) → two (count, size)."""
    out = []
    for name, v, default in (("min", lo, -np.inf), ("max", hi, np.inf)):
        if v is None:
            a = np.full((count, size), default)
        else:
            a = np.asarray(v, dtype=float)
            if a.ndim == 0:
                a = np.full((count, size), float(a))
            elif a.shape == (size,):
                a = np.broadcast_to(a, (count, size)).copy()
            elif a.shape != (count, size):
                raise ConfigError(f"{field}_{name}", f"expected a scalar, shape ({size},) or ({count}, {size}), got {a.shape}")
            if np.isnan(a).any():
                raise ConfigError(f"{field}_{name}", "NaN in a bound (use ±inf for none)")
        out.append(a)
    lo_a, hi_a = out
    bad = np.argwhere(lo_a > hi_a)
    if len(bad):
        i, j = bad[0]
        raise ConfigError(field, f"lower bound above upper bound at step {i}, component {j}: {lo_a[i, j]} > {hi_a[i, j]}")
    return lo_a, hi_a


def _extra_vector(val, size: int, name: str) -> np.ndarray | None:
    """An :class:`ExtraStep` vector as float (size,), or None; ValueError on another shape."""
    if val is None:
        return None
    a = np.asarray(val, dtype=float)
    if a.shape != (size,):
        raise ValueError(f"extra.{name}: expected {size} values, got shape {a.shape}")
    return a


def _extra_rows(val, shape: tuple[int, int], name: str) -> np.ndarray | None:
    """An :class:`ExtraStep` block of row values as float ``shape``, or None; ValueError on another shape."""
    if val is None:
        return None
    r = np.asarray(val, dtype=float)
    if r.shape != shape:
        raise ValueError(f"extra.{name}: expected shape {shape}, got {r.shape}")
    return r


class LinearMPC:
    """Linear MPC in ΔU for a discrete model (see the module docstring).

    Args:
        model: the discrete model (A, B, C); C gives the cost outputs y.
        hp: prediction horizon Hp [steps], ≥ 1.
        hu: control horizon Hu [steps], 1 ≤ Hu ≤ Hp.
        hw: first step of the tracking cost Hw [steps], 1 ≤ Hw ≤ Hp.
        Q: output weight [1/(output unit)²]: scalar, (p,) diagonal, (p, p), or per step
            (Hp − Hw + 1, p, p) for i = Hw…Hp; symmetric positive semidefinite.
        R: move weight [1/(input unit)²]: scalar, (m,), (m, m), or per step (Hu, m, m) for
            i = 0…Hu−1; symmetric positive semidefinite (R = 0 allowed when the tracking cost
            alone determines ΔU).
        du_min, du_max: slew limits on Δu [input unit per step]: None, scalar, (m,) or (Hu, m).
        u_min, u_max: range limits on u [input unit]: None, scalar, (m,) or (Hu, m).
        y_min, y_max: limits on the constrained outputs C_c·x [output unit] for i = 1…Hp:
            None, scalar, (p_c,) or (Hp, p_c).
        C_con: (p_c, n) constrained-output matrix; defaults to the model's C.
        u_safe: (m,) input of the last-resort fallback (hover); defaults to zero. It must
            satisfy the range constraints of the first step.
        extra: extra variables and rows (:class:`ExtraSpec`), for composers.
        settings: OSQP settings and acceptance test (:class:`SolverSettings`).

    Raises:
        ConfigError: on any inconsistent shape, horizon, weight or bound.

    Attributes:
        Psi, Upsilon, Theta: the state prediction X = Ψ·x + Υ·u(k−1) + Θ·ΔU over i = 1…Hp,
            shapes (Hp·n, n), (Hp·n, m), (Hp·n, Hu·m); read-only.
        Psi_y, Upsilon_y, Theta_y: the same for the cost outputs over i = Hw…Hp.
        H: ΘᵀQΘ + R, the Hessian of V in ΔU (for reference; never inverted).
        A_con: (n_rows, n_z) dense copy of the QP's constraint matrix (base rows, then extra).
        n_du, n_s, n_z, n_rows: sizes of ΔU, s, z = (ΔU, s), and of the constraint rows.
    """

    def __init__(
        self,
        model: LinearModel,
        hp: int,
        hu: int,
        hw: int = 1,
        Q=1.0,
        R=0.0,
        *,
        du_min=None,
        du_max=None,
        u_min=None,
        u_max=None,
        y_min=None,
        y_max=None,
        C_con=None,
        u_safe=None,
        extra: ExtraSpec | None = None,
        settings: SolverSettings | None = None,
    ):
        if not isinstance(model, LinearModel):
            raise ConfigError("model", f"expected a LinearModel, got {type(model).__name__}")
        if model.dt_s is None:
            raise ConfigError("model", "expected a discrete model (discretise it first)")
        settings = SolverSettings() if settings is None else settings
        if not isinstance(settings, SolverSettings):
            raise ConfigError("settings", f"expected SolverSettings, got {type(settings).__name__}")
        self.model = model
        self.settings = settings
        A, B, C = model.A, model.B, model.C
        n, m, p = model.n_states, model.n_inputs, model.n_outputs
        hp = _positive_int(hp, "hp")
        hu = _positive_int(hu, "hu")
        hw = _positive_int(hw, "hw")
        if hu > hp:
            raise ConfigError("hu", f"the control horizon Hu = {hu} must not exceed the prediction horizon Hp = {hp}")
        if hw > hp:
            raise ConfigError("hw", f"the first costed step Hw = {hw} must not exceed the prediction horizon Hp = {hp}")
        self.n, self.m, self.p = n, m, p
        self.hp, self.hu, self.hw = hp, hu, hw
        nw = hp - hw + 1  # costed steps
        self.n_du = nd = hu * m
        self.n_y = ny = nw * p

        # ---- prediction matrices over i = 1..Hp, by recursion (no powers, no inverses)
        Apow = np.empty((hp + 1, n, n))
        Sblk = np.empty((hp + 1, n, m))  # S_i = sum_{l<i} A^l B
        Apow[0] = np.eye(n)
        Sblk[0] = 0.0
        for i in range(hp):
            Apow[i + 1] = A @ Apow[i]
            Sblk[i + 1] = A @ Sblk[i] + B
        Theta = np.zeros((hp, n, hu, m))
        for i in range(1, hp + 1):
            for j in range(min(i, hu)):
                Theta[i - 1, :, j, :] = Sblk[i - j]
        self.Psi = Apow[1:].reshape(hp * n, n)
        self.Upsilon = Sblk[1:].reshape(hp * n, m)
        self.Theta = Theta.reshape(hp * n, nd)
        self.Psi_y, self.Upsilon_y, self.Theta_y = self._outputs(C, hw)

        # ---- weights and the least-squares factor M = [S_Q Θ_y; S_R] = Q1 R1 (once)
        self.Q = _weights(Q, nw, p, "Q")
        self.R = _weights(R, hu, m, "R")
        SQ = scipy.linalg.block_diag(*[_psd_sqrt(q, f"Q[{hw + i}]") for i, q in enumerate(self.Q)])
        SR = scipy.linalg.block_diag(*[_psd_sqrt(r, f"R[{i}]") for i, r in enumerate(self.R)])
        Qblk = scipy.linalg.block_diag(*self.Q)
        Rblk = scipy.linalg.block_diag(*self.R)
        Q1, R1 = scipy.linalg.qr(np.vstack([SQ @ self.Theta_y, SR]), mode="economic")
        d = np.abs(np.diag(R1))
        if d.min() <= RANK_RTOL * max(d.max(), 1e-300):
            raise ConfigError(
                "R",
                "the cost does not determine ΔU (the least-squares matrix [S_Q Θ; S_R] is rank deficient): "
                "make R positive definite, or weight outputs that every move affects",
            )
        self._R1 = np.asfortranarray(R1)
        self._trtrs = scipy.linalg.get_lapack_funcs("trtrs", (self._R1,))
        # c = Q1ᵀ b = G ε with G = Q1[:ny]ᵀ S_Q (b is zero below S_Q ε); ε = T − Ψ_y x − Υ_y u,
        # so c = K (T, x, u) with K = [G, −G Ψ_y, −G Υ_y], split into its reference block K_T
        # (nd, ny) and its (x, u) block K_xu; K_T·T is reused while T is unchanged
        G = Q1[:ny].T @ SQ
        self._K_xu = np.hstack([-G @ self.Psi_y, -G @ self.Upsilon_y])
        self._reuse_T = G.size >= REUSE_MIN_ENTRIES
        self._K_T = np.ascontiguousarray(G) if self._reuse_T else None
        self._K = None if self._reuse_T else np.hstack([G, self._K_xu])
        self._T_last = np.full(ny, np.nan)  # the reference K_T·T was last computed for (NaN: none)
        self._KT_last = np.zeros(nd)
        # QP gradient q = −2 Θ_yᵀ Q ε = K_q (T, x, u)
        W2 = 2.0 * self.Theta_y.T @ Qblk
        self._Kq = np.hstack([-W2, W2 @ self.Psi_y, W2 @ self.Upsilon_y])
        H = self.Theta_y.T @ Qblk @ self.Theta_y + Rblk
        self.H = 0.5 * (H + H.T)

        # ---- constraints
        self.du_min, self.du_max = _bounds(du_min, du_max, hu, m, "du")
        self.u_min, self.u_max = _bounds(u_min, u_max, hu, m, "u")
        Cc = C if C_con is None else np.asarray(C_con, dtype=float)
        if Cc.ndim != 2 or Cc.shape[1] != n or not np.isfinite(Cc).all():
            raise ConfigError("C_con", f"expected a finite (p_c, {n}) matrix, got shape {Cc.shape}")
        self.C_con = Cc
        pc = Cc.shape[0]
        self.y_min, self.y_max = _bounds(y_min, y_max, hp, pc, "y")
        self.u_safe = np.zeros(m) if u_safe is None else np.asarray(u_safe, dtype=float).reshape(-1)
        if self.u_safe.shape != (m,) or not np.isfinite(self.u_safe).all():
            raise ConfigError("u_safe", f"expected {m} finite numbers, got {u_safe!r}")
        if (self.u_safe < self.u_min[0]).any() or (self.u_safe > self.u_max[0]).any():
            raise ConfigError("u_safe", "the safe input must satisfy the range constraints")
        self.extra = extra
        self.n_s = ns = self._check_extra_spec(extra) if extra is not None else 0
        self.n_z = nz = nd + ns
        self._build_rows(Cc)
        for M_ in (self.Psi, self.Upsilon, self.Theta, self.Psi_y, self.Upsilon_y, self.Theta_y, self.H):
            M_.setflags(write=False)

        # ---- the QP solver, set up once (only the vectors change per step; extra rows' values may)
        self._qp: _OSQP | None = None
        self._daqp: _DAQP | None = None
        want_daqp = settings.qp_solver == "daqp" and (ns == 0 or bool((self._s_weight > 0).all()))
        self.qp_solver = "daqp" if want_daqp else "osqp"
        if self.n_rows and want_daqp:
            # P = 2·blockdiag(H, diag(w)) = LᵀL with L = √2·blockdiag(R₁, diag(√w))
            L = np.zeros((nz, nz))
            L[:nd, :nd] = math.sqrt(2.0) * R1
            if ns:
                L[nd:, nd:] = np.diag(np.sqrt(2.0 * self._s_weight))
            self._daqp = _DAQP(L, self.A_con, self._l, self._u, settings, model.dt_s)
        elif self.n_rows:
            P = np.zeros((nz, nz))
            P[:nd, :nd] = 2.0 * self.H
            if ns:
                P[nd:, nd:] = np.diag(2.0 * self._s_weight)
            mask = self.A_con != 0.0
            if extra is not None:
                mask[self._r_ex] |= self._pat  # structural entries kept even when zero now
            cols, rows = np.nonzero(mask.T)  # column-major = CSC order
            indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=nz))])
            A_csc = sp.csc_matrix((self.A_con[rows, cols], rows, indptr), shape=(self.n_rows, nz))
            ex = rows >= self._r_ex.start
            self._ax_idx = np.flatnonzero(ex).astype(np.int64)  # their positions in A's CSC data
            self._ax_flat = rows[ex] * nz + cols[ex]  # ... and in A_con (row-major), for take()
            self._qp = _OSQP(sp.csc_matrix(np.triu(P)), A_csc, self._l.copy(), self._u.copy(), settings,
                             model.dt_s)
        self._q = np.zeros(nz)
        self._v = np.zeros(ny + n + m)  # (T, x, u) stacked
        self._A_dirty = False
        if extra is not None:
            # views of the extra rows in A_con and in the bounds, written in place each step
            self._A_ex = self.A_con[self._r_ex]
            self._l_ex, self._u_ex = self._l[self._r_ex], self._u[self._r_ex]
            # the relaxation's s without a linear cost is the same every step: computed once
            self._s_free = self._s_min(np.zeros(ns))
            self._zero_s = np.zeros(ns)  # s* without a linear cost on s (read only)
            self._zero_s.setflags(write=False)
        self.reset()

    # ------------------------------------------------------------------ construction helpers
    def _outputs(self, Cm: np.ndarray, first: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """blockdiag(Cm)·(Ψ, Υ, Θ) over the steps i = first…Hp."""
        n, hp = self.n, self.hp
        k = hp - first + 1
        rows = slice((first - 1) * n, hp * n)

        def blk(M_: np.ndarray) -> np.ndarray:
            return np.einsum("pn,inc->ipc", Cm, M_[rows].reshape(k, n, -1)).reshape(k * Cm.shape[0], -1)

        return blk(self.Psi), blk(self.Upsilon), blk(self.Theta)

    def _check_extra_spec(self, e: ExtraSpec) -> int:
        if not isinstance(e, ExtraSpec):
            raise ConfigError("extra", f"expected an ExtraSpec, got {type(e).__name__}")
        ns = e.n_vars
        if isinstance(ns, bool) or not isinstance(ns, (int, np.integer)) or ns < 0:
            raise ConfigError("extra.n_vars", f"expected a non-negative integer, got {ns!r}")
        w = np.asarray(e.weight, dtype=float).reshape(-1)
        lo = np.asarray(e.lower, dtype=float).reshape(-1)
        hi = np.asarray(e.upper, dtype=float).reshape(-1)
        for name, v in (("weight", w), ("lower", lo), ("upper", hi)):
            if v.shape != (ns,):
                raise ConfigError(f"extra.{name}", f"expected {ns} values, got shape {v.shape}")
            if np.isnan(v).any():
                raise ConfigError(f"extra.{name}", "NaN (use ±inf for no bound)")
        if not np.isfinite(w).all() or (w < 0).any():
            raise ConfigError("extra.weight", "expected finite non-negative weights")
        if (lo > hi).any():
            raise ConfigError("extra", "lower bound above upper bound of an extra variable")
        if ((w == 0) & ~(np.isfinite(lo) | np.isfinite(hi))).any():
            raise ConfigError("extra.weight", "an extra variable without a quadratic weight needs a finite bound")
        pd_ = np.asarray(e.pattern_du, dtype=bool)
        ps = np.asarray(e.pattern_s, dtype=bool)
        if pd_.ndim != 2 or pd_.shape[1] != self.n_du:
            raise ConfigError("extra.pattern_du", f"expected shape (n_rows, {self.n_du}), got {pd_.shape}")
        if ps.shape != (pd_.shape[0], ns):
            raise ConfigError("extra.pattern_s", f"expected shape ({pd_.shape[0]}, {ns}), got {ps.shape}")
        self._s_weight, self._s_lower, self._s_upper = w, lo, hi
        # fixed per spec, so not recomputed each step: 2w, which variables have a weight, and the
        # flat indices of the off-pattern entries the row values given at a step are checked at
        self._s_2w = 2.0 * w
        self._s_neg2w = -self._s_2w  # −q/(2w) = q/(−2w) exactly: one division, no negation
        self._s_pos = w > 0
        self._s_all_weighted = bool(self._s_pos.all())
        self._pat = np.hstack([pd_, ps])
        self._n_ex = int(pd_.shape[0])
        self._shape_du, self._shape_s = pd_.shape, ps.shape
        self._off_du_flat, self._off_s_flat = np.flatnonzero(~pd_), np.flatnonzero(~ps)
        return int(ns)

    def _build_rows(self, Cc: np.ndarray) -> None:
        """Constraint rows on z = (ΔU, s): slew, range, outputs, boxes of s, extra rows."""
        n, m, hp, hu, nd, nz = self.n, self.m, self.hp, self.hu, self.n_du, self.n_z
        pc = Cc.shape[0]
        blocks: list[np.ndarray] = []
        shift_src: list[np.ndarray] = []  # for each row, the row it inherits its dual from
        base = 0

        def add(E: np.ndarray, src: np.ndarray) -> slice:
            nonlocal base
            blocks.append(E)
            shift_src.append(src)
            r = slice(base, base + len(E))
            base += len(E)
            return r

        def shifted(idx: np.ndarray, stride: int, start: int) -> np.ndarray:
            # the row constraining (step i+1, same component) in the previous step's problem
            pos = {int(v): start + k for k, v in enumerate(idx)}
            return np.array([pos.get(int(v) + stride, -1) for v in idx], dtype=int)

        def fin(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
            return np.flatnonzero(np.isfinite(lo).ravel() | np.isfinite(hi).ravel())

        # slew: Δu(k+i|k) itself
        sl = fin(self.du_min, self.du_max)
        E = np.zeros((len(sl), nz))
        E[np.arange(len(sl)), sl] = 1.0
        self._r_sl = add(E, shifted(sl, m, base))
        # range: u(k+i) − u(k−1) = Σ_{j≤i} Δu(k+j)
        rg = fin(self.u_min, self.u_max)
        E = np.zeros((len(rg), nz))
        E[:, :nd] = np.kron(np.tril(np.ones((hu, hu))), np.eye(m))[rg]
        self._r_rg = add(E, shifted(rg, m, base))
        self._rg_comp = rg % m  # the component of u(k−1) each range row is shifted by
        # every step and component bounded: the rows are (Hu, m) and u(k−1) broadcasts over them
        self._rg_full = len(rg) == hu * m
        self._rg_lo = np.maximum(self.u_min.ravel()[rg], -OSQP_INFTY)
        self._rg_hi = np.minimum(self.u_max.ravel()[rg], OSQP_INFTY)
        # outputs: C_c x̂(k+i) = C_c Ψ_i x + C_c Υ_i u + C_c Θ_i ΔU, i = 1..Hp
        yc = fin(self.y_min, self.y_max)
        def ein(M_: np.ndarray) -> np.ndarray:
            return np.einsum("pn,inc->ipc", Cc, M_.reshape(hp, n, -1)).reshape(hp * pc, -1)

        E = np.zeros((len(yc), nz))
        E[:, :nd] = ein(self.Theta)[yc]
        self._r_yc = add(E, shifted(yc, pc, base))
        self._Kc = np.hstack([ein(self.Psi)[yc], ein(self.Upsilon)[yc]])  # free response of (x, u)
        self._yc_lo = np.maximum(self.y_min.ravel()[yc], -OSQP_INFTY)
        self._yc_hi = np.minimum(self.y_max.ravel()[yc], OSQP_INFTY)
        # boxes of the extra variables
        if self.n_s:
            sb = np.flatnonzero(np.isfinite(self._s_lower) | np.isfinite(self._s_upper))
            E = np.zeros((len(sb), nz))
            E[np.arange(len(sb)), nd + sb] = 1.0
            self._r_sb = add(E, base + np.arange(len(sb)))
        else:
            sb = np.zeros(0, dtype=int)
            self._r_sb = add(np.zeros((0, nz)), np.zeros(0, dtype=int))
        # extra rows (values per step, pattern fixed)
        ne = self.extra.n_rows if self.extra is not None else 0
        self._r_ex = add(np.zeros((ne, nz)), base + np.arange(ne))
        self.A_con = np.vstack(blocks)
        self.n_rows = len(self.A_con)
        self._y_src = np.concatenate(shift_src).astype(int)
        self._has_rg, self._has_yc = bool(len(rg)), bool(len(yc))
        # bounds, ±OSQP_INFTY for none; the range/output rows are refilled every step. l and u are
        # the two rows of one array, so that a bound minus A·z is one ufunc call for both
        self._lu = np.empty((2, self.n_rows))
        self._lu[0], self._lu[1] = -OSQP_INFTY, OSQP_INFTY
        self._l, self._u = self._lu
        self._l[self._r_sl] = np.maximum(self.du_min.ravel()[sl], -OSQP_INFTY)
        self._u[self._r_sl] = np.minimum(self.du_max.ravel()[sl], OSQP_INFTY)
        if self.n_s:
            self._l[self._r_sb] = np.maximum(self._s_lower[sb], -OSQP_INFTY)
            self._u[self._r_sb] = np.minimum(self._s_upper[sb], OSQP_INFTY)
        if self._rg_full:
            self._rg_lo2, self._rg_hi2 = self._rg_lo.reshape(hu, m), self._rg_hi.reshape(hu, m)
            self._l_rg2, self._u_rg2 = self._l[self._r_rg].reshape(hu, m), self._u[self._r_rg].reshape(hu, m)
        # per-step work buffers (the solver and the acceptance test copy what they keep)
        self._zero_rows = np.zeros(self.n_rows)  # the multipliers of an answer without a solver (read only)
        self._zero_rows.setflags(write=False)
        self._viol_buf = np.empty((2, self.n_rows))  # (l − A·z, A·z − u) of the acceptance test
        self._viol_flat = self._viol_buf.reshape(-1)
        # the applied first move is clipped into these boxes (rounding-level clean-up)
        self._du0_lo, self._du0_hi = self.du_min[0].copy(), self.du_max[0].copy()
        self._u0_lo, self._u0_hi = self.u_min[0].copy(), self.u_max[0].copy()
        self._clip_du0 = bool(np.isfinite(self._du0_lo).any() or np.isfinite(self._du0_hi).any())
        self._clip_u0 = bool(np.isfinite(self._u0_lo).any() or np.isfinite(self._u0_hi).any())

    # ------------------------------------------------------------------ public helpers
    def reset(self) -> None:
        """Forget the previous plan and all counters (call before each flight)."""
        self._plan_du: np.ndarray | None = None  # flat ΔU of the last good plan
        self._plan_u_prev: np.ndarray | None = None  # the u(k−1) it was computed with
        self._plan_s = np.zeros(self.n_s)
        self._plan_y = np.zeros(self.n_rows)
        self._plan_age = 0
        self._consecutive = 0
        self.counts: dict[str, int] = {
            "solves": 0,
            "unconstrained_shortcut": 0,
            "qp_solves": 0,
            "failures": 0,
            "fallbacks": 0,
            "fallback_shifted": 0,
            "fallback_safe": 0,
            "max_consecutive_failures": 0,
            "qp_iterations_total": 0,
            "qp_iterations_max": 0,
            "qp_overruns": 0,
        }
        self.max_violation = 0.0  # largest row violation of an accepted QP answer [row units]
        #: A_con·z of the last answer that was checked against the rows (shortcut or QP), or None
        self.row_values: np.ndarray | None = None
        self.status_counts: dict[str, int] = {}
        self.fallback_events: list[tuple[float | None, str, str]] = []
        if self._qp is not None:
            self._qp.warm_start(np.zeros(self.n_z), np.zeros(self.n_rows))
        if self._daqp is not None:
            self._daqp.clear_working_set()

    def predict(self, x, u_prev, du) -> np.ndarray:
        """Predicted states x̂(k+i|k), i = 1…Hp, shape (Hp, n), for the moves ``du`` (Hu, m)."""
        du = np.asarray(du, dtype=float).reshape(-1)
        return (self.Psi @ np.asarray(x, dtype=float) + self.Upsilon @ np.asarray(u_prev, dtype=float) + self.Theta @ du).reshape(self.hp, self.n)

    def predict_outputs(self, x, u_prev, du) -> np.ndarray:
        """Predicted cost outputs ŷ(k+i|k), i = Hw…Hp, shape (Hp − Hw + 1, p)."""
        du = np.asarray(du, dtype=float).reshape(-1)
        return (self.Psi_y @ np.asarray(x, dtype=float) + self.Upsilon_y @ np.asarray(u_prev, dtype=float) + self.Theta_y @ du).reshape(-1, self.p)

    def shifted_plan(self, out: np.ndarray | None = None) -> np.ndarray | None:
        """The last good plan's moves shifted to this tick, (Hu, m), zeros appended; None if none.

        With the input applied at the last tick as u(k−1), this continues the last plan's
        input sequence from this tick on: the trajectory a composer may linearise about.
        ``out``: a flat (Hu·m,) array to write the moves into (zeros without a plan) and
        return, instead of a new (Hu, m) array or None.
        """
        if out is not None:
            if self._plan_du is None:
                out.fill(0.0)
            else:
                k = min(self._plan_age + 1, self.hu) * self.m
                out[: self.n_du - k] = self._plan_du[k:]
                out[self.n_du - k :] = 0.0
            return out
        if self._plan_du is None:
            return None
        du = self._plan_du.reshape(self.hu, self.m)
        out = np.zeros((self.hu, self.m))
        a = min(self._plan_age + 1, self.hu)
        out[: self.hu - a] = du[a:]
        return out

    def least_squares(self, x, u_prev, ref, *, q_du=None) -> np.ndarray:
        """The unconstrained minimiser ΔU* (flat, Hu·m) by QR; ``q_du`` adds a linear cost.

        R₁·ΔU = Q₁ᵀ·b, and with a linear term gᵀΔU: R₁·ΔU = Q₁ᵀ·b − R₁⁻ᵀ·g/2 (two triangular
        solves with the factor computed at construction; nothing is inverted).
        """
        v = self._stack(x, u_prev, ref)
        return self._lsq(v, None if q_du is None else np.asarray(q_du, dtype=float))

    def qp_gradient(self, x, u_prev, ref) -> np.ndarray:
        """q of the QP in ΔU, −2·Θ_yᵀ·Q·ε (without a composer's linear term)."""
        return self._Kq @ self._stack(x, u_prev, ref)

    def _stack(self, x, u_prev, ref) -> np.ndarray:
        v = np.empty(self.n_y + self.n + self.m)
        v[: self.n_y] = np.asarray(ref, dtype=float).reshape(-1)
        v[self.n_y : self.n_y + self.n] = x
        v[self.n_y + self.n :] = u_prev
        return v

    def _lsq(self, v: np.ndarray, q_du: np.ndarray | None) -> np.ndarray:
        """ΔU*: R₁·ΔU = c − R₁⁻ᵀ·q_du/2, c = K·(T, x, u) (or K_T·T, reused, + K_xu·(x, u))."""
        if self._reuse_T:
            ny = self.n_y
            T = v[:ny]
            if not all_true(T == self._T_last):  # a NaN never compares equal: never reused
                self._K_T.dot(T, out=self._KT_last)
                self._T_last[:] = T
            c = self._K_xu.dot(v[ny:])
            c += self._KT_last
        else:
            c = self._K.dot(v)
        if q_du is not None:
            w, _ = self._trtrs(self._R1, 0.5 * q_du, trans=1)
            c -= w
        du, _ = self._trtrs(self._R1, c)
        return du

    # ------------------------------------------------------------------ the step
    def solve(self, x, u_prev, ref, extra: ExtraStep | None = None, t: float | None = None, *,
              try_shortcut: bool = True) -> Solution:
        """One MPC step; a solver failure never raises (see the module docstring).

        Args:
            x: (n,) measured state x(k).
            u_prev: (m,) input applied at the previous tick, u(k−1).
            ref: (Hp − Hw + 1, p) or flat: the reference r(k+i|k) for i = Hw…Hp.
            extra: this step's values for the :class:`ExtraSpec` (if the MPC has one).
            t: time [s], only for the log messages and fallback events.
            try_shortcut: False sends a step with constraint rows straight to the QP solver,
                without the shortcut's test (a composer that expects a row to be active, e.g.
                because one was at its last step, saves the test; the answer is the same
                minimiser either way, to the solver's tolerance).

        Returns:
            The :class:`Solution`; ``u`` is what to apply.

        Raises:
            ValueError: a wrongly shaped or non-finite argument. That is a caller's bug, not a
                solver failure; it is checked here because OSQP silently accepts vectors of
                the wrong length.
            KeyboardInterrupt: OSQP was interrupted (SIGINT).
        """
        n, m, ny = self.n, self.m, self.n_y
        v = self._v
        try:
            v[:ny] = ref if np.ndim(ref) == 1 else np.asarray(ref).reshape(-1)
            v[ny : ny + n] = x
            v[ny + n :] = u_prev
        except ValueError:
            raise ValueError(
                f"expected x of {n} values, u_prev of {m}, ref of {ny} ((Hp−Hw+1)×p); got shapes "
                f"{np.shape(x)}, {np.shape(u_prev)}, {np.shape(ref)}"
            ) from None
        up = v[ny + n :].copy()
        self.counts["solves"] += 1
        q_du = q_s = None
        if self.extra is not None:
            q_du, q_s = self._apply_extra(ExtraStep() if extra is None else extra)
        elif extra is not None:
            raise ValueError("extra values given, but the MPC was built without an ExtraSpec")
        # ---- the minimiser of the relaxation (unconstrained in ΔU, boxes of s)
        du = self._lsq(v, q_du)
        if not math.isfinite(du.dot(du)):  # NaN/inf anywhere (cheaper than isfinite().all())
            raise ValueError("non-finite state, previous input, reference or extra cost")
        shortcut = self.n_rows == 0 or (try_shortcut and self.settings.shortcut)
        s = (self._s_relaxed(q_s) if self.n_s else self._plan_s) if shortcut else None
        if self.n_rows == 0:
            return self._accept(du, s, up, None, SOURCE_UNCONSTRAINED, "shortcut", 0)
        l, u = self._step_bounds(v, up)
        Az = None
        if s is not None:
            z = np.concatenate([du, s]) if self.n_s else du
            Az = self.A_con.dot(z)
            if all_true(Az >= l) and all_true(Az <= u):
                self.row_values = Az
                self.counts["unconstrained_shortcut"] += 1
                return self._accept(du, s, up, None, SOURCE_UNCONSTRAINED, "shortcut", 0)
        if self._daqp is not None:
            return self._solve_daqp(du, q_s, None if self.n_s else Az, up, t)
        return self._solve_qp(v, up, q_du, q_s, t)

    def _step_bounds(self, v: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This step's l, u (written in place into the problem's): range and output rows move.

        Range row (i, j) is shifted by u_j(k−1) itself (an element, not a product: the same
        value as a selection matrix times u(k−1)), output rows by their free response.
        """
        l, u = self._l, self._u
        if self._has_rg:
            if self._rg_full:  # (Hu, m) views: u(k−1) broadcasts over the steps
                np.subtract(self._rg_lo2, up, out=self._l_rg2)
                np.subtract(self._rg_hi2, up, out=self._u_rg2)
            else:
                upc = up[self._rg_comp]
                np.subtract(self._rg_lo, upc, out=l[self._r_rg])
                np.subtract(self._rg_hi, upc, out=u[self._r_rg])
        if self._has_yc:
            free = self._Kc.dot(v[self.n_y :])
            np.subtract(self._yc_lo, free, out=l[self._r_yc])
            np.subtract(self._yc_hi, free, out=u[self._r_yc])
        return l, u

    def condensed_qp(self, x, u_prev, ref) -> tuple[np.ndarray, ...]:
        """This step's QP in ΔU, (P, q, A, l, u): min ½ΔUᵀPΔU + qᵀΔU, l ≤ A·ΔU ≤ u (copies).

        The problem :meth:`solve` hands its solver, for an MPC without extra variables or rows
        (for references and benchmarks; ±OSQP_INFTY for no bound).
        """
        if self.extra is not None:
            raise ValueError("condensed_qp: an MPC with extra variables needs its ExtraStep; not supported")
        v = self._stack(x, u_prev, ref)
        l, u = self._step_bounds(v, v[self.n_y + self.n :].copy())
        return 2.0 * np.array(self.H), self._Kq @ v, self.A_con.copy(), l.copy(), u.copy()

    def _apply_extra(self, e: ExtraStep) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Validate one step's extra values and load rows and bounds into the problem.

        Every value is checked as given by a user (shapes, finite values, the declared pattern,
        lower ≤ upper), with few numpy calls: new row values are checked only when given (the
        rows already held were checked when they came), at the off-pattern entries found once
        from the :class:`ExtraSpec` (one gather and one count per block), and written in place into ``A_con``; the bounds are
        clamped to ±OSQP_INFTY straight into the problem's l, u (they are rewritten every step,
        so a step that raises leaves nothing a later step would use).
        """
        nd, ne = self.n_du, self._n_ex
        q_du = _extra_vector(e.q_du, nd, "q_du")
        q_s = _extra_vector(e.q_s, self.n_s, "q_s")
        if q_s is not None and not all_true(np.isfinite(q_s)):
            raise ValueError("extra.q_s: non-finite")
        if e.rows_du is not None or e.rows_s is not None:
            r_du = _extra_rows(e.rows_du, self._shape_du, "rows_du")
            r_s = _extra_rows(e.rows_s, self._shape_s, "rows_s")
            if not ((r_du is None or all_true(np.isfinite(r_du))) and (r_s is None or all_true(np.isfinite(r_s)))):
                raise ValueError("extra rows: non-finite values")
            # the values at the off-pattern positions (flat indices fixed per spec), all zero
            if (r_du is not None and np.count_nonzero(r_du.take(self._off_du_flat))) or (
                    r_s is not None and np.count_nonzero(r_s.take(self._off_s_flat))):
                raise ValueError("extra rows: a non-zero outside the declared pattern (OSQP's structure is fixed)")
            if r_du is not None:
                self._A_ex[:, :nd] = r_du
            if r_s is not None:
                self._A_ex[:, nd:] = r_s
            # sent to the solver only on the steps that call it
            self._A_dirty = self._daqp is not None or (self._qp is not None and len(self._ax_idx) > 0)
        lo, hi = self._l_ex, self._u_ex
        if e.lower is None:
            lo.fill(-OSQP_INFTY)
        else:
            np.maximum(_extra_vector(e.lower, ne, "lower"), -OSQP_INFTY, out=lo)
        if e.upper is None:
            hi.fill(OSQP_INFTY)
        else:
            np.minimum(_extra_vector(e.upper, ne, "upper"), OSQP_INFTY, out=hi)
        if not all_true(lo <= hi):  # false for a NaN too
            raise ValueError("extra rows: NaN bound or lower bound above upper bound")
        return q_du, q_s

    def _s_relaxed(self, q_s: np.ndarray | None) -> np.ndarray | None:
        """Minimiser of w·s² + q_s·s over each extra variable's box (None if unbounded).

        Without a linear cost (q_s None) it is the same at every step: a copy of the one
        computed at construction.
        """
        if q_s is None:
            return None if self._s_free is None else self._s_free.copy()
        return self._s_min(q_s)

    def _s_min(self, q: np.ndarray) -> np.ndarray | None:
        lo, hi = self._s_lower, self._s_upper
        if self._s_all_weighted:  # finite: q is (checked by the caller), every w > 0
            s = q / self._s_neg2w
            np.minimum(np.maximum(s, lo, out=s), hi, out=s)
            return s
        else:
            pos = self._s_pos
            s = np.where(q > 0, lo, np.where(q < 0, hi, 0.0))  # linear (or flat) cost: the bound downhill
            s[pos] = -q[pos] / self._s_2w[pos]
        # clip into the box: the same values as np.clip(s, lo, hi), signed zeros included,
        # without its Python-level wrapper
        np.minimum(np.maximum(s, lo, out=s), hi, out=s)
        return s if all_true(np.isfinite(s)) else None

    def _solve_qp(self, v: np.ndarray, up: np.ndarray, q_du, q_s, t: float | None) -> Solution:
        nd, ns = self.n_du, self.n_s
        q = self._q
        np.matmul(self._Kq, v, out=q[:nd])
        if q_du is not None:
            q[:nd] += q_du
        if ns:
            q[nd:] = 0.0 if q_s is None else q_s
        qp = self._qp
        l, u = self._l, self._u
        if self._A_dirty:  # new extra-row values: OSQP refactors its KKT matrix once here
            qp.update_A(self.A_con.take(self._ax_flat), self._ax_idx)
            self._A_dirty = False
        qp.update_vectors(q, l, u)
        if self.settings.warm_start == "shifted" and self._plan_du is not None:
            xw = self.shifted_plan().reshape(-1)
            if ns:
                xw = np.concatenate([xw, self._plan_s])
            src = self._y_src
            yw = np.where(src >= 0, self._plan_y[np.maximum(src, 0)], 0.0)
            qp.warm_start(xw, yw)
        st, it, z, y = qp.solve()
        if st == _SIGINT:
            self._count_qp(_STATUS_NAMES[st], it)
            raise KeyboardInterrupt("OSQP interrupted")
        return self._judge(_STATUS_NAMES.get(st, str(st)), st in _USABLE, it, z, y, up, t)

    def _solve_daqp(self, du: np.ndarray, q_s, Az: np.ndarray | None, up: np.ndarray, t: float | None) -> Solution:
        """The constrained step by DAQP, from the relaxation's minimiser (see :class:`_DAQP`).

        z* = (ΔU*, s*) with ΔU* the least-squares minimiser (linear term included) and s* the
        unconstrained minimiser of each slack's cost, −q_s/(2w) (its box is a row like any other).
        """
        ns = self.n_s
        qp = self._daqp
        if ns:
            zs = np.concatenate((du, self._zero_s if q_s is None else q_s / self._s_neg2w))
            Az = self.A_con.dot(zs)
        else:
            zs = du
            if Az is None:
                Az = self.A_con.dot(zs)
        if self._A_dirty:  # new extra-row values: their rows of M = A·L⁻¹ are recomputed here
            qp.update_rows(self._r_ex, self._A_ex)
            self._A_dirty = False
        if self.settings.warm_start == "shifted" and self._plan_du is not None:
            qp.set_working_set(self._plan_y, self._y_src)
        flag, it, z, lam = qp.solve(zs, Az, self._lu)
        name = _DAQP_STATUS.get(flag) or f"daqp_exit_{flag}"
        sol = self._judge(name, flag in _DAQP_USABLE, it, z, lam, up, t)
        if sol.fallback and name not in _OVERRUN:
            # an overrun's working set is progress towards this problem's (and the next one's)
            # active set; after an infeasible or degenerate solve it is not
            qp.clear_working_set()
        return sol

    def _count_qp(self, name: str, it: int) -> None:
        c = self.counts
        c["qp_solves"] += 1
        c["qp_iterations_total"] += it
        if it > c["qp_iterations_max"]:
            c["qp_iterations_max"] = it
        if name in _OVERRUN:
            c["qp_overruns"] += 1
        self.status_counts[name] = self.status_counts.get(name, 0) + 1

    def _judge(self, name: str, usable: bool, it: int, z: np.ndarray, y: np.ndarray | None, up: np.ndarray,
               t: float | None) -> Solution:
        """Count a QP answer and accept it, or fall back (the acceptance test of the module)."""
        self._count_qp(name, it)
        reason = ""
        if not usable:
            reason = name
        elif z.shape != (self.n_z,) or not math.isfinite(z.dot(z)):  # NaN/inf (or |z| > 1e154: rejected too)
            reason = f"{name} with a non-finite solution"
        else:
            Az = self.A_con.dot(z)
            # (l − Az, u − Az), the second row negated (exactly) to Az − u: the largest violation
            # of either bound in one reduction
            np.multiply(np.subtract(self._lu, Az, out=self._viol_buf), _LOWER_UPPER_SIGN, out=self._viol_buf)
            viol = max_of(self._viol_flat)
            if viol > self.settings.violation_tol:
                reason = f"{name}, but a constraint is violated by {viol:.3g}"
            elif viol > self.max_violation:
                self.max_violation = viol
            self.row_values = Az
        if reason:
            return self._fallback(up, reason, name, it, t)
        nd = self.n_du
        return self._accept(z[:nd], z[nd:], up, y, SOURCE_QP, name, it)

    def _accept(self, du: np.ndarray, s: np.ndarray, up: np.ndarray, y: np.ndarray | None, source: str, status: str, it: int) -> Solution:
        """Store a good plan and return it; the applied move is clipped into its boxes."""
        m = self.m
        self._plan_du, self._plan_u_prev, self._plan_s, self._plan_age = du, up, s, 0
        if self._qp is not None or self._daqp is not None:
            self._plan_y = y if y is not None else self._zero_rows
        self._consecutive = 0
        return Solution(self._clip_first(up, up + du[:m]), du.reshape(self.hu, m), s, source, status, it)

    def _clip_first(self, up: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """u0 with its move clipped into the slew box, then u0 into the range box."""
        if self._clip_du0:
            u0 = up + np.minimum(np.maximum(u0 - up, self._du0_lo), self._du0_hi)
        if self._clip_u0:  # range last: it is the safety limit (u0 is this step's own array)
            np.minimum(np.maximum(u0, self._u0_lo, out=u0), self._u0_hi, out=u0)
        return u0

    def _fallback(self, up: np.ndarray, reason: str, status: str, it: int, t: float | None) -> Solution:
        c = self.counts
        c["failures"] += 1
        c["fallbacks"] += 1
        self._consecutive += 1
        if self._consecutive > c["max_consecutive_failures"]:
            c["max_consecutive_failures"] = self._consecutive
        max_shift = self.hu - 1 if self.settings.max_shift is None else self.settings.max_shift
        du = np.zeros((self.hu, self.m))
        if self._plan_du is not None and self._plan_age + 1 <= max_shift:
            self._plan_age += 1
            # u(k+a|k−a) of the last good plan (computed at age 0 from its own u(k−1))
            plan_u = self._plan_u_prev + np.cumsum(self._plan_du.reshape(self.hu, self.m), axis=0)
            u = self._clip_first(up, plan_u[min(self._plan_age, self.hu - 1)])
            source = SOURCE_SHIFTED
            c["fallback_shifted"] += 1
        else:
            u = self.u_safe.copy()
            source = SOURCE_SAFE
            c["fallback_safe"] += 1
            self._plan_du = None
        du[0] = u - up
        when = f"t = {t:.3f} s: " if t is not None else ""
        what = "the shifted previous plan" if source == SOURCE_SHIFTED else "the safe input"
        n_fb = c["fallbacks"]
        level = logging.WARNING if n_fb <= FALLBACK_WARNINGS else logging.DEBUG
        more = " (further fallbacks of this flight are logged at DEBUG level; see stats())" if n_fb == FALLBACK_WARNINGS else ""
        log.log(level, "%sMPC solve failed (%s); applying %s%s", when, reason, what, more)
        if len(self.fallback_events) < 100:
            self.fallback_events.append((t, reason, source))
        return Solution(u, du, self._plan_s.copy(), source, status, it)

    def stats(self) -> dict[str, Any]:
        """Counters since :meth:`reset` (JSON-serialisable), for ``metrics.json``."""
        out: dict[str, Any] = dict(self.counts)
        out["qp_status_counts"] = dict(sorted(self.status_counts.items()))
        out["qp_solver"] = self.qp_solver
        out["max_qp_time_budget_s"] = self.settings.time_budget_s(self.model.dt_s)
        out["max_qp_violation"] = self.max_violation
        out["fallback_events"] = [{"t_s": t, "reason": r, "input": s} for t, r, s in self.fallback_events[:20]]
        return out
