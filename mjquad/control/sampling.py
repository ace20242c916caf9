"""The sampling planner's core, independent of the vehicle: control sequences as splines over a
horizon, Gaussian noise on their knots, and the two updates (MPPI's weighted mean, predictive
sampling's best sample). :mod:`mjquad.control.mppi` rolls the samples out on a quadrotor; a test
rolls them out on a double integrator.

**Knots anchored in time.** A sequence of n_u inputs over K control steps (period h) is given by
J knots, one every Δ = ``knot_dt_s`` (a whole number of control periods), at the absolute times
T_j = T_0 + j·Δ with T_0 the last knot time at or before the tick. Between ticks the knots stay
where they are in time; when the tick passes a knot time the first knot is dropped and the last
one repeated (:meth:`SplinePlanner.advance`). This is the exact shift of the previous plan for
any interpolation: a plan re-used one tick later is the same function of time. (Knots relative
to the tick would need the spline re-sampled at shifted times each tick, which a zero-order hold
cannot do: it would stay where it is and fall behind.)

**Interpolation**, a fixed matrix per phase (t − T_0)/h, so that a batch of N knot sets becomes N
sequences in one matrix product:

- ``zero``: zero-order hold, u(t) = knot j for T_j ≤ t < T_{j+1}. The sampled sequence is a
  staircase: every step of it is a jump in the rate command, but no sample wastes any of its
  noise on smoothness, and each knot acts for Δ on its own, which is what the noise is scaled for.
- ``cubic``: Catmull–Rom through the knots (C¹, interpolating; the ends clamped by repeating the
  end knots). Smooth commands from few knots, MJPC's default; a knot's noise acts on its
  neighbours' intervals too (the interpolant of a single perturbed knot spans 4Δ), so the same
  σ explores the position about twice as much as the zero-order hold.

``cubic`` is the default: the rates it commands are continuous, which the rate loop follows
without the jerks of the staircase, and its smoothness lets knots be few (Δ = 0.1 s over a 0.5 s
horizon: 7 knots of 4 inputs, 28 numbers to sample instead of 100 per-step inputs).

**Noise.** Each sample i perturbs the nominal knots by ε_i ~ N(0, diag σ²) per knot and input
(σ in the inputs' own units), drawn from the generator the planner is given (the run's seed, so a
run is bit-reproducible); the perturbed knots are then clipped to the inputs' bounds
(``low``, ``high``): the sampled sequence is what the vehicle can be asked. One sample is the
nominal itself (ε = 0), so the update can never choose worse than the shifted previous plan.

**Updates.** With S_i the cost of sample i and V_i its (clipped) knots:

- MPPI (Williams et al. 2017): V = Σ w_i V_i, w_i ∝ exp(−(S_i − min S)/λ). λ sets how greedy
  it is: λ → 0 is the best sample, λ → ∞ the plain mean. The costs of a quadrotor rollout span
  orders of magnitude from hovering in open space to threading a gap, so a fixed λ is too greedy
  in one place and too blind in another; the controller uses the *adaptive* form
  λ = λ_rel · (median S − min S) (:func:`adaptive_temperature`), which keeps the weights'
  effective sample size about fixed: the half of the samples that are below the median
  share the weight at ratios exp(−1/λ_rel) and up. :func:`mppi_weights` takes λ itself, for a
  caller that wants the fixed-λ form (the double-integrator test).
- Predictive sampling (Howell et al. 2022): V = V_argmin S, no weighting.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "SPLINE_KINDS",
    "UPDATES",
    "interpolation_matrix",
    "mppi_weights",
    "adaptive_temperature",
    "effective_sample_size",
    "SplinePlanner",
]

#: The interpolations of the knots (module docstring).
SPLINE_KINDS = ("zero", "cubic")
#: The updates: MPPI's weighted mean, predictive sampling's best sample.
UPDATES = ("mppi", "best")
#: A knot spacing within this of a whole number of control periods counts as one [-].
_WHOLE_TOL = 1e-9


def interpolation_matrix(phase_s: float, n_steps: int, dt_s: float, *, knot_dt_s: float, n_knots: int, kind: str) -> np.ndarray:
    """M (n_steps, n_knots): the inputs at times phase + k·h (k = 0 … n_steps − 1, relative to the
    first knot) as M @ knots, for knots every ``knot_dt_s`` [s] (the last one held beyond its time).
    """
    if kind not in SPLINE_KINDS:
        raise ValueError(f"spline kind must be one of {SPLINE_KINDS}, got {kind!r}")
    M = np.zeros((n_steps, n_knots))
    for k in range(n_steps):
        s = (phase_s + k * dt_s) / knot_dt_s
        j = int(math.floor(s + _WHOLE_TOL))
        if kind == "zero" or j >= n_knots - 1:
            M[k, min(j, n_knots - 1)] = 1.0
            continue
        f = max(s - j, 0.0)
        # Catmull–Rom on knots j−1, j, j+1, j+2 (clamped to the ends)
        w = (0.5 * (-f + 2 * f * f - f ** 3), 0.5 * (2 - 5 * f * f + 3 * f ** 3),
             0.5 * (f + 4 * f * f - 3 * f ** 3), 0.5 * (-f * f + f ** 3))
        for i, wi in zip((j - 1, j, j + 1, j + 2), w):
            M[k, min(max(i, 0), n_knots - 1)] += wi
    return M


def mppi_weights(costs: np.ndarray, temperature: float) -> np.ndarray:
    """The MPPI weights w_i ∝ exp(−(S_i − min S)/λ), summing to 1 (λ > 0; non-finite costs weigh 0)."""
    s = np.where(np.isfinite(costs), costs, np.inf)
    w = np.exp(-(s - s.min()) / temperature)
    return w / w.sum()


def adaptive_temperature(costs: np.ndarray, relative: float) -> float:
    """λ = ``relative`` · (median S − min S) over the finite costs (module docstring), at least a
    tiny positive number (all costs equal: any λ gives the plain mean).
    """
    s = costs[np.isfinite(costs)]
    spread = float(np.median(s) - s.min()) if s.size else 0.0
    return max(relative * spread, np.finfo(float).tiny)


def effective_sample_size(weights: np.ndarray) -> float:
    """Kish's effective sample size 1/Σ w_i² of normalised weights."""
    return float(1.0 / np.sum(np.square(weights)))


class SplinePlanner:
    """Sampled splines around a nominal plan that moves with time (module docstring).

    Args:
        n_inputs: n_u, inputs per step.
        n_steps: K, control steps of the horizon.
        dt_s: h, the control period [s].
        knot_dt_s: Δ, the knot spacing [s], a whole number of control periods.
        kind: ``zero`` or ``cubic`` (:data:`SPLINE_KINDS`).
        noise_std: σ (n_u,) per input, in the inputs' units.
        low, high: (n_u,) the inputs' bounds (the knots are clipped to them).
        nominal: (n_u,) the inputs the plan starts as, and the knot appended at each shift.
        rng: the generator of the noise.

    Attributes:
        knots: (J, n_u) the nominal knots (J = ⌈K h/Δ⌉ + 2, enough for any phase and the
            cubic's right neighbour).
        phase_steps: control steps since the first knot's time.
    """

    def __init__(self, n_inputs: int, n_steps: int, dt_s: float, knot_dt_s: float, kind: str,
                 noise_std, low, high, nominal, rng: np.random.Generator):
        ratio = knot_dt_s / dt_s
        if abs(ratio - round(ratio)) > _WHOLE_TOL * max(1.0, ratio) or round(ratio) < 1:
            raise ValueError(f"knot spacing {knot_dt_s:g} s is not a whole number of control periods ({dt_s:g} s)")
        self.n_inputs, self.n_steps, self.dt_s, self.kind = n_inputs, n_steps, dt_s, kind
        self.steps_per_knot = int(round(ratio))
        self.knot_dt_s = self.steps_per_knot * dt_s
        self.n_knots = int(math.ceil(n_steps / self.steps_per_knot)) + 2
        self.noise_std = np.broadcast_to(np.asarray(noise_std, dtype=float), (n_inputs,)).copy()
        self.low = np.broadcast_to(np.asarray(low, dtype=float), (n_inputs,)).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=float), (n_inputs,)).copy()
        self.nominal = np.clip(np.asarray(nominal, dtype=float), self.low, self.high)
        self.rng = rng
        self.knots = np.tile(self.nominal, (self.n_knots, 1))
        self.phase_steps = 0
        self._M = [interpolation_matrix(p * dt_s, n_steps, dt_s, knot_dt_s=self.knot_dt_s, n_knots=self.n_knots, kind=kind)
                   for p in range(self.steps_per_knot)]

    @property
    def matrix(self) -> np.ndarray:
        """The interpolation matrix (K, J) of the current phase."""
        return self._M[self.phase_steps]

    def advance(self, n_ticks: int = 1) -> None:
        """Move the plan on by ``n_ticks`` control periods (drop the knots passed, repeat the last)."""
        for _ in range(n_ticks):
            self.phase_steps += 1
            if self.phase_steps == self.steps_per_knot:
                self.phase_steps = 0
                self.knots = np.concatenate([self.knots[1:], self.knots[-1:]], axis=0)

    def sequence(self, knots: np.ndarray | None = None) -> np.ndarray:
        """The inputs (K, n_u) of ``knots`` (J, n_u) (default: the nominal), or (N, K, n_u) of (N, J, n_u)."""
        return self.matrix @ (self.knots if knots is None else knots)

    def sample(self, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
        """(knots (N, J, n_u), sequences (N, K, n_u)) of N samples: the nominal first (no noise),
        then N − 1 perturbed by the noise, the knots and the sequences clipped to the bounds (a
        cubic between two knots at a bound may overshoot it).
        """
        eps = self.rng.standard_normal((n_samples, self.n_knots, self.n_inputs)) * self.noise_std
        eps[0] = 0.0
        knots = np.clip(self.knots[None] + eps, self.low, self.high)
        return knots, np.clip(self.sequence(knots), self.low, self.high)

    def update(self, knots: np.ndarray, costs: np.ndarray, *, rule: str, temperature: float) -> np.ndarray:
        """Set the nominal knots from the samples ``knots`` (N, J, n_u) and their ``costs`` (N,) by
        ``rule`` (``mppi``: weighted mean at λ = ``temperature``; ``best``: the cheapest); returns
        the weights (N,) used (one-hot for ``best``).
        """
        if rule == "best":
            w = np.zeros(len(costs))
            w[int(np.argmin(np.where(np.isfinite(costs), costs, np.inf)))] = 1.0
        elif rule == "mppi":
            w = mppi_weights(costs, temperature)
        else:
            raise ValueError(f"update rule must be one of {UPDATES}, got {rule!r}")
        self.knots = np.tensordot(w, knots, axes=1)
        return w
