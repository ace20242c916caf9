"""The nonlinear optimal control problem of ``nmpc`` and its real-time iteration
(docs/controllers.md#nonlinear-mpc-nmpc): multiple shooting on the shared rigid-body model
(:mod:`mjquad.dynamics.rigid_body`), one Gauss–Newton QP per tick, condensed and solved by DAQP.

**The problem** (one vehicle, N shooting intervals of lengths Δt_k over the horizon T_h):

    min  Σ_{k=1..N} Δt_{k−1}‖x_k ⊟ r_k‖²_Q + ‖x_N ⊟ r_N‖²_{Q_N}
       + Σ_{k=0..N−1} Δt_k (‖(u_k − u_r,k)/(m g)‖²_R + ‖(u_k − u_{k−1})/(m g Δt_k)‖²_{R_Δ})
       + ρ Σ s
    s.t. x_0 = x̂,  x_{k+1} = F(x_k, u_k, Δt_k)          (RK4 of the rigid body, inputs held)
         u_lo ≤ u_k ≤ u_hi                              (every actuator's ctrlrange)
         e3ᵀR(q_k)e3 + s_tilt ≥ cos(tilt_max)             (the tilt cone, optional)
         ‖p_k,xy − c_j‖ + s_j ≥ R_j + r_hull + margin      (each obstacle, soft)
         s ≥ 0

with x the 13-number state (p, v, q w-first, ω), u the vehicle's actuator controls (rotor
thrusts [N]), x ⊟ r the 12-number tangent difference (position, velocity, attitude as a rotation
vector in the body frame, body rate), u_{−1} the input applied last. The weights are integrated
over time (each term times the interval it stands for), so a change of the node count samples
the same problem more or less finely. The slacks s enter with the linear penalty ρ: an exact
penalty (the soft constraint holds exactly whenever the hard one is feasible and ρ exceeds its
multiplier) that never makes the QP infeasible.

**The grid.** The first interval is the control period T (the input the plant holds until the
next tick is exactly the one predicted over it); the other N − 1 share the rest of the horizon
equally. At the next tick the grid moves on by T, and the previous solution is interpolated
onto the moved grid (its states linearly, the quaternion renormalised; its inputs as held):
the **shift** that warm-starts the iteration. The interpolation weights depend only on the grid
and are computed once.

**The real-time iteration** (Diehl, Bock & Schlöder 2005; acados' ``SQP_RTI``). Per tick:

1. x̄_0 ← x̂ (the measured state, or its prediction over the latency), x̄_k, ū_k ← the shift;
2. linearise each interval at (x̄_k, ū_k): F_k = F(x̄_k, ū_k), A_k = ∂F/∂δx, B_k = ∂F/∂u in the
   tangent, and the gaps d_k = F_k ⊟ x̄_{k+1} (multiple shooting: the guess need not be a
   trajectory); the Jacobians are the exact derivatives of the model's own RK4 step, by the
   complex step (:func:`linearise`);
3. condense: δx_{k+1} = A_k δx_k + B_k δu_k + d_k with δx_0 = 0 gives δx = Γ δu + c, and the
   Gauss–Newton QP in δu (N·n_u numbers) and the slacks: H = Γᵀ W Γ + R̄, dense;
4. solve it with DAQP (simple bounds on δu, the tilt and clearance rows linearised about x̄);
5. take the full step, ū ← ū + δu, x̄ ← x̄ ⊞ δx, and apply ū_0.

Iterated at one tick until the step vanishes (:meth:`RTISolver.solve` with ``iterations``) this
is a Gauss–Newton SQP whose fixed point is the optimum; one iteration per tick is the RTI.
The QP's size: n_z = N·n_u + 1 + n_obs variables, N·(1 + n_obs) constraint rows plus the bounds
(1 s in 20 nodes on a quadrotor: 81 variables, 20 rows without obstacles).

Condensed DAQP rather than a sparse (Riccati or OSQP) solver: measured by ``bench/bench_nmpc.py``
(BENCHMARKS.md), the dense QP of 80 variables costs DAQP less than OSQP's sparse factorisation
of the 320-variable multiple-shooting QP, and condensing is three batched matrix products.
DAQP is called on the whole QP each tick (``daqp.solve``: it factors H itself) rather than through
the linear MPC's adapter (:mod:`mjquad.control.qp`), whose least-distance form keeps one factor
of a Hessian that is fixed for the whole flight; here H changes at every tick.
"""

from __future__ import annotations

import dataclasses

import daqp
import numpy as np
import scipy.linalg
from scipy.linalg.blas import dsyrk as _syrk

from mjquad.dynamics.rigid_body import (
    QUAT,
    STATE_SIZE,
    TANGENT_SIZE,
    RigidBodyModel,
    quat_multiply,
    quat_xi,
    state_minus,
)

__all__ = [
    "COMPLEX_STEP",
    "SLACK_REGULARISATION",
    "OcpWeights",
    "OcpGrid",
    "OcpReference",
    "QPResult",
    "RTISolver",
    "linearise",
    "attitude_of_thrust",
]

#: Imaginary step of the complex-step derivative [-]: the derivative is Im F(x + iεv)/ε, exact
#: to rounding for any ε (no subtraction), and Re F(x + iεv) = F(x) + O(ε²) is F(x) exactly in
#: double precision at ε = 1e-30 (ε² = 1e-60 is far below the rounding of any state).
COMPLEX_STEP = 1e-30
#: Quadratic weight on each slack, relative to its linear penalty ρ [1/unit]: DAQP needs a
#: positive definite Hessian; 1e-3/ρ per unit² changes the exact penalty's solution by at most
#: s²·1e-3, nothing at s = 0.
SLACK_REGULARISATION = 1e-3
#: DAQP's exit flags that carry a usable solution (1 solved, 2 solved with soft constraints).
_DAQP_OK = (1, 2)


@dataclasses.dataclass(frozen=True)
class OcpWeights:
    """Diagonal weights of the OCP, integrated over time (module docstring).

    Attributes:
        state: (12,) on (δp, δv, δθ, δω) per second [1/(unit² s)].
        terminal: (12,) on the last node's error [1/unit²].
        input: (n_u,) on (u − u_r)/(m g) per second [1/s].
        input_rate: (n_u,) on (u_k − u_{k−1})/(m g Δt_k) per second [s].
        slack: ρ, the exact penalty per unit of a slack [1/unit].
    """

    state: np.ndarray
    terminal: np.ndarray
    input: np.ndarray
    input_rate: np.ndarray
    slack: float


@dataclasses.dataclass(frozen=True)
class OcpGrid:
    """The shooting grid: ``dt_s`` (N,) the intervals [s], ``times_s`` (N + 1,) the nodes from 0."""

    dt_s: np.ndarray
    times_s: np.ndarray

    @classmethod
    def build(cls, horizon_s: float, nodes: int, first_s: float) -> "OcpGrid":
        """N = ``nodes`` intervals over ``horizon_s`` [s], the first of ``first_s`` [s] and the
        rest equal (all equal when ``first_s`` is horizon_s/N).
        """
        if nodes < 2:
            dt = np.array([float(horizon_s)])
        else:
            rest = (horizon_s - first_s) / (nodes - 1)
            dt = np.concatenate([[first_s], np.full(nodes - 1, rest)])
        return cls(dt_s=dt, times_s=np.concatenate([[0.0], np.cumsum(dt)]))

    @property
    def nodes(self) -> int:
        return len(self.dt_s)

    def shift_weights(self, by_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Interpolation of a solution on this grid at the nodes moved on by ``by_s`` [s]:
        (i0, i1, w1) for the states, x'(k) = (1 − w1) x[i0] + w1 x[i1] (clamped at the last
        node), and the index of the input held at each moved interval's start.
        """
        t = self.times_s + by_s
        i0 = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, self.nodes - 1)
        i1 = np.minimum(i0 + 1, self.nodes)
        span = self.times_s[i1] - self.times_s[i0]
        w1 = np.clip((t - self.times_s[i0]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
        beyond = t >= self.times_s[-1]
        i0 = np.where(beyond, self.nodes, i0)
        w1 = np.where(beyond, 0.0, w1)
        ui = np.minimum(np.searchsorted(self.times_s, t[:-1], side="right") - 1, self.nodes - 1)
        return i0, i1, w1, ui


@dataclasses.dataclass
class OcpReference:
    """The reference at the N + 1 nodes: states (N + 1, 13) and inputs (N, n_u)."""

    states: np.ndarray
    inputs: np.ndarray


@dataclasses.dataclass
class QPResult:
    """One QP: DAQP's exit flag, its iterations, and whether the step was taken."""

    flag: int
    iterations: int
    ok: bool


def attitude_of_thrust(f: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4), w first, whose body z is along the thrust directions f (n, 3)
    and whose heading is ``yaw_rad`` (n,): the yaw about world z, then the smallest rotation
    taking the yawed z onto f (the attitude a reference's acceleration asks, by flatness).
    """
    f = np.asarray(f, dtype=float)
    z = f / np.linalg.norm(f, axis=1, keepdims=True)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    # z in the yawed frame: R_z(ψ)ᵀ z
    zx, zy, zz = c * z[:, 0] + s * z[:, 1], -s * z[:, 0] + c * z[:, 1], z[:, 2]
    tilt = np.stack([1.0 + zz, -zy, zx, np.zeros_like(zz)], axis=1)  # (1 + e3·z', e3 × z')
    tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
    yaw = np.stack([np.cos(0.5 * yaw_rad), np.zeros_like(yaw_rad), np.zeros_like(yaw_rad), np.sin(0.5 * yaw_rad)], axis=1)
    return quat_multiply(yaw, tilt)


def linearise(model: RigidBodyModel, x: np.ndarray, u: np.ndarray, *, dt_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F(x_k, u_k, Δt_k) (N, 13) and its tangent Jacobians A (N, 12, 12), B (N, 12, n_u) for N
    intervals at once: the exact derivatives of the model's own RK4 step
    (:meth:`RigidBodyModel.step` without clipping), by the complex step.

    One RK4 call (:meth:`RigidBodyModel.step_columns`) on complex columns: per interval the
    nominal state, then the state perturbed along the attitude's tangent directions (δθ through
    ½ Ξ(q)) and along ω, then the body wrench perturbed along its 4 components. Im F / ε gives
    those columns of J·E; B is ∂F/∂w times the wrench per input. The position and velocity
    columns are known exactly and not computed: nothing in the model depends on p, and without
    drag v enters only ṗ = v, so a step moves δp by δv·h and δv by itself (with drag, v is
    perturbed like ω). The projection P(F) (2 Ξ(q⁺)ᵀ on the quaternion rows) takes the columns to
    the tangent at F, as :meth:`RigidBodyModel.jacobians` does.
    """
    n, nt = x.shape[0], TANGENT_SIZE
    eps = COMPLEX_STEP
    drag = bool(model.drag_nspm)
    # perturbed directions: (tangent column, state rows it moves) for v (with drag), θ, ω
    nv = 3 if drag else 0
    nc = 1 + nv + 6 + 4
    s = np.empty((STATE_SIZE, n, nc), dtype=complex)
    s[...] = x.T[:, :, None]
    idx = np.arange(3)
    if drag:
        s[3 + idx, :, 1 + idx] += 1j * eps
    s[QUAT, :, 1 + nv:4 + nv] += (0.5j * eps) * np.transpose(quat_xi(x[:, QUAT]), (1, 0, 2))
    s[10 + idx, :, 4 + nv + idx] += 1j * eps
    Bw = model.body_wrench_matrix
    w = np.empty((4, n, nc), dtype=complex)
    w[...] = (Bw @ u.T)[:, :, None]
    w[np.arange(4), :, 7 + nv + np.arange(4)] += 1j * eps
    h = np.repeat(np.asarray(dt_s, dtype=float), nc)
    out = model.step_columns(s.reshape(STATE_SIZE, -1), w.reshape(4, -1), h).reshape(STATE_SIZE, n, nc)
    f = np.ascontiguousarray(out[:, :, 0].real.T)
    J = out[:, :, 1:].imag * (1.0 / eps)  # (13, N, nc − 1): ∂F/∂(δv, δθ, δω, w)
    Jt = np.empty((n, nt, nc - 1))  # in the tangent at F
    Jt[:, 0:6] = np.transpose(J[0:6], (1, 0, 2))
    Jt[:, 9:12] = np.transpose(J[10:13], (1, 0, 2))
    Jt[:, 6:9] = 2.0 * np.einsum("nqi,qnc->nic", quat_xi(f[:, QUAT]), J[QUAT])
    A = np.zeros((n, nt, nt))
    A[:, idx, idx] = 1.0  # ∂p⁺/∂p = I, nothing else depends on p
    if drag:
        A[:, :, 3:6] = Jt[:, :, 0:3]
    else:
        A[:, idx, 3 + idx] = np.asarray(dt_s, dtype=float)[:, None]  # δp⁺ = δp + h δv
        A[:, 3 + idx, 3 + idx] = 1.0
    A[:, :, 6:12] = Jt[:, :, nv:nv + 6]
    B = Jt[:, :, nv + 6:] @ Bw
    return f, A, B


class RTISolver:
    """The OCP of the module docstring on one vehicle's model, with its warm start between ticks.

    Args:
        model: the vehicle's rigid-body model (actuator inputs).
        grid: the shooting grid (:class:`OcpGrid`).
        weights: :class:`OcpWeights`.
        shift_s: how far the grid moves on between calls [s] (the control period).
        cos_tilt_min: cos(tilt_max) of the tilt cone, or None for none.
        obstacles: (n_obs, 3) rows (c_x [m], c_y [m], required centre distance [m]).
        max_iter: DAQP's iteration limit per QP.
    """

    def __init__(self, model: RigidBodyModel, grid: OcpGrid, weights: OcpWeights, *, shift_s: float,
                 cos_tilt_min: float | None = None, obstacles: np.ndarray | None = None, max_iter: int = 1000):
        self.model, self.grid, self.weights = model, grid, weights
        n, nu, nt = grid.nodes, model.input_size, TANGENT_SIZE
        self.n, self.nu = n, nu
        self.cos_tilt_min = cos_tilt_min
        self.max_iter = int(max_iter)
        self.obstacles = np.zeros((0, 3)) if obstacles is None else np.asarray(obstacles, dtype=float).reshape(-1, 3)
        n_obs = len(self.obstacles)
        self.n_slack = (1 if cos_tilt_min is not None else 0) + n_obs
        self.nz = n * nu + self.n_slack
        self.mg = model.mass_kg * model.gravity_mps2
        dt = grid.dt_s
        # state weights per node 1..N (the interval ending there), the last plus the terminal
        W = np.outer(dt, weights.state)
        W[-1] += weights.terminal
        self._w = W.reshape(-1)  # (N·12,)
        # input terms: Σ Δt_k r (u_k − u_r)²/(mg)² + Σ Δt_k r_Δ ((u_k − u_{k−1})/(mg Δt_k))²
        r_in = (np.outer(dt, weights.input) / self.mg**2).reshape(-1)
        r_rate = (np.outer(1.0 / dt, weights.input_rate) / self.mg**2).reshape(-1)
        D = np.eye(n * nu) - np.eye(n * nu, k=-nu)
        self._r_in, self._r_rate, self._D = r_in, r_rate, D
        H_u = np.diag(r_in) + D.T @ (r_rate[:, None] * D)
        self._H_const = np.zeros((self.nz, self.nz))
        self._H_const[: n * nu, : n * nu] = H_u
        rho = float(weights.slack)
        for j in range(self.n_slack):
            self._H_const[n * nu + j, n * nu + j] = SLACK_REGULARISATION * rho
        self._f_slack = np.full(self.n_slack, rho)
        self._m_rows = n * (1 if cos_tilt_min is not None else 0) + n * n_obs
        self._G = np.zeros((n, nt, n * nu + 1))  # [Γ | c] by node (δx_{k+1} rows)
        self._sqrt_w = np.sqrt(self._w)
        self._i0, self._i1, self._w1, self._ui = grid.shift_weights(shift_s)
        self.lo = np.tile(model.input_low, n)
        self.hi = np.tile(model.input_high, n)
        self.x = None  # (N + 1, 13) the current guess / solution
        self.u = None  # (N, n_u)
        self.u_prev = None
        self.last: QPResult | None = None

    # ------------------------------------------------------------------ the warm start

    def initialise(self, x0: np.ndarray, u0: np.ndarray) -> None:
        """Guess: every node at x0, every input u0 (hover, at the first tick)."""
        self.x = np.tile(np.asarray(x0, dtype=float), (self.n + 1, 1))
        self.u = np.tile(np.asarray(u0, dtype=float), (self.n, 1))
        self.u_prev = np.asarray(u0, dtype=float).copy()

    def shift(self) -> None:
        """Move the solution on by the control period (module docstring)."""
        x = self.x
        w1 = self._w1[:, None]
        xs = (1.0 - w1) * x[self._i0] + w1 * x[self._i1]
        xs[:, QUAT] /= np.linalg.norm(xs[:, QUAT], axis=1, keepdims=True)
        self.x = xs
        self.u = self.u[self._ui]

    # ------------------------------------------------------------------ one SQP iteration

    def iterate(self, x0: np.ndarray, ref: OcpReference) -> QPResult:
        """One Gauss–Newton SQP iteration from the current guess with x_0 = ``x0`` (the step is
        taken only when the QP was solved; otherwise the guess stays).
        """
        n, nu, nt = self.n, self.nu, TANGENT_SIZE
        xbar, ubar = self.x, self.u
        xbar[0] = x0
        f, A, B = linearise(self.model, xbar[:-1], ubar, dt_s=self.grid.dt_s)
        # the gaps d_k = F_k ⊟ x̄_{k+1} and the errors x̄_k ⊟ r_k, in one call (N + N, 12)
        de = state_minus(np.concatenate([f, xbar[1:]]), np.concatenate([xbar[1:], ref.states[1:]]))
        d = de[:n]
        # condense: δx_{k+1} = A_k δx_k + B_k δu_k + d_k, δx_0 = 0, as δx_{k+1} = G_k [δu; 1]: one
        # product per node carries Γ's row block and the constant c_k together
        m = n * nu
        G = self._G
        G[0] = 0.0
        G[0, :, 0:nu] = B[0]
        G[0, :, m] = d[0]
        for k in range(1, n):
            Gk = G[k]
            np.matmul(A[k], G[k - 1], out=Gk)
            Gk[:, k * nu:(k + 1) * nu] = B[k]
            Gk[:, m] += d[k]
        Gm = G.reshape(n * nt, m + 1)[:, :m]
        c = G[:, :, m]
        e = (de[n:] + c).reshape(-1)  # the error at δu = 0
        WG = self._w[:, None] * Gm
        # Γᵀ W Γ by a symmetric rank-k update: its upper triangle (all the Cholesky reads)
        H = self._H_const.copy()
        H[:m, :m] += _syrk(1.0, self._sqrt_w[:, None] * Gm, trans=1)
        g = np.empty(self.nz)
        du_ref = (ubar - ref.inputs).reshape(-1)
        rate = self._D @ ubar.reshape(-1)
        rate[:nu] -= self.u_prev
        g[: n * nu] = WG.T @ e + self._r_in * du_ref + self._D.T @ (self._r_rate * rate)
        g[n * nu:] = self._f_slack
        A_rows, lo_rows = self._rows(xbar, G, c)
        blo = np.concatenate([self.lo - ubar.reshape(-1), np.zeros(self.n_slack), lo_rows])
        bup = np.concatenate([self.hi - ubar.reshape(-1), np.full(self.n_slack, 1e30), np.full(len(lo_rows), 1e30)])
        z, flag, iters = self.solve_qp(H, g, A_rows, bup, blo)
        ok = flag in _DAQP_OK and z is not None and bool(np.all(np.isfinite(z)))
        if ok:
            du = z[: n * nu]
            dx = (Gm @ du).reshape(n, nt) + c
            self.u = np.clip(ubar + du.reshape(n, nu), self.model.input_low, self.model.input_high)
            self.x = _plus(xbar, dx)
        self.last = QPResult(flag=int(flag), iterations=int(iters), ok=ok)
        return self.last

    def solve_qp(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, bup: np.ndarray, blo: np.ndarray):
        """(z, exit flag, iterations) of min ½zᵀHz + gᵀz, blo ≤ (z, A z) ≤ bup (the first n_z
        bounds simple; the slacks last); H's upper triangle is read, its lower one need not be set.

        First the shortcut: the minimiser over δu with the slacks at 0, by a Cholesky solve. When
        it keeps every bound and row, it is the QP's solution (no constraint is active, and the
        slacks' bound s ≥ 0 is, with multiplier ρ > 0: the KKT conditions hold), and DAQP is not
        called (flag 1, 0 iterations). Otherwise DAQP solves the whole QP.
        """
        m = self.n * self.nu
        try:
            cf = scipy.linalg.cho_factor(H[:m, :m], check_finite=False)
        except np.linalg.LinAlgError:
            cf = None
        if cf is not None:
            du = -scipy.linalg.cho_solve(cf, g[:m], check_finite=False)
            if (np.all(du >= blo[:m]) and np.all(du <= bup[:m])
                    and (A.shape[0] == 0 or np.all(A[:, :m] @ du >= blo[self.nz:]))):
                z = np.zeros(self.nz)
                z[:m] = du
                return z, 1, 0
        H = np.triu(H) + np.triu(H, 1).T  # the whole matrix for DAQP
        z, _, flag, info = daqp.solve(H, g, A, bup, blo, iter_limit=self.max_iter)
        return z, flag, info["iterations"]

    def _rows(self, xbar: np.ndarray, G: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tilt and clearance rows in z and their lower bounds, linearised about x̄_1..N."""
        n, nu = self.n, self.nu
        A = np.zeros((self._m_rows, self.nz))
        lo = np.empty(self._m_rows)
        r = 0
        j = n * nu
        if self.cos_tilt_min is not None:
            q = xbar[1:, QUAT]
            qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
            r31 = 2.0 * (qx * qz - qw * qy)
            r32 = 2.0 * (qy * qz + qw * qx)
            r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
            # e3ᵀR(q̄ ⊗ Exp δθ)e3 ≈ R33 − R32 δθ_x + R31 δθ_y
            A[0:n, : n * nu] = -r32[:, None] * G[:, 6, : n * nu] + r31[:, None] * G[:, 7, : n * nu]
            A[0:n, j] = 1.0
            lo[0:n] = self.cos_tilt_min - (r33 - r32 * c[:, 6] + r31 * c[:, 7])
            r, j = n, j + 1
        for cx, cy, dist in self.obstacles:
            dx, dy = xbar[1:, 0] - cx, xbar[1:, 1] - cy
            norm = np.maximum(np.hypot(dx, dy), 1e-9)
            nx, ny = dx / norm, dy / norm
            A[r:r + n, : n * nu] = nx[:, None] * G[:, 0, : n * nu] + ny[:, None] * G[:, 1, : n * nu]
            A[r:r + n, j] = 1.0
            lo[r:r + n] = dist - (norm + nx * c[:, 0] + ny * c[:, 1])
            r, j = r + n, j + 1
        return A, lo

    def solve(self, x0: np.ndarray, ref: OcpReference, *, iterations: int = 1, tol: float = 0.0) -> QPResult:
        """``iterations`` SQP iterations at one tick (1: the RTI), stopping early when the input
        step's largest change is at most ``tol`` [N].
        """
        res = None
        for _ in range(iterations):
            before = self.u.copy()
            res = self.iterate(x0, ref)
            if not res.ok or np.max(np.abs(self.u - before)) <= tol:
                break
        return res

    def cost(self, x0: np.ndarray, ref: OcpReference) -> float:
        """The OCP's cost of the current guess's inputs, rolled out from x0 (no slacks)."""
        x = np.empty((self.n + 1, STATE_SIZE))
        x[0] = x0
        for k in range(self.n):
            x[k + 1] = self.model.step(x[k], self.u[k], float(self.grid.dt_s[k]), clip=False)
        e = state_minus(x[1:], ref.states[1:]).reshape(-1)
        du = (self.u - ref.inputs).reshape(-1)
        rate = self._D @ self.u.reshape(-1)
        rate[:self.nu] -= self.u_prev
        return float(e @ (self._w * e) + du @ (self._r_in * du) + rate @ (self._r_rate * rate))


def _plus(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """x̄_1..N ⊞ δx (x̄_0 stays): states (N + 1, 13), steps (N, 12)."""
    out = x.copy()
    out[1:, 0:6] += dx[:, 0:6]
    out[1:, 10:13] += dx[:, 9:12]
    th = dx[:, 6:9]
    ang = np.linalg.norm(th, axis=1)
    half = 0.5 * ang
    k = np.where(ang > 1e-12, np.sin(half) / np.where(ang > 1e-12, ang, 1.0), 0.5)
    e = np.concatenate([np.cos(half)[:, None], k[:, None] * th], axis=1)
    out[1:, QUAT] = quat_multiply(x[1:, QUAT], e)
    return out

