"""The obstacle MPC's parameters: the thesis' obstacle cost and its danger zone, the clearance rows
at their times, the tie-break, and the position MPC's parameters they go with
(:class:`ObstacleMPCParams`); the hull's reach at a tilt.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from mjquad.control.mpc_params import MPCParams
from mjquad.control.params import check_knobs, knob, knob_like
from mjquad.errors import ConfigError

__all__ = [
    "THESIS_OBSTACLE_ANGLE_DEG",
    "ObstacleParams",
    "hull_reach_m",
    "ObstacleMPCParams",
]


#: The thesis' angles on the obstacle flight (§8.3, "≈ ±6°"): this controller's tilt limit [deg].
THESIS_OBSTACLE_ANGLE_DEG = 6.0


@dataclasses.dataclass(frozen=True)
class ObstacleParams:
    """Parameters of the obstacle terms (gaps are hull-to-surface clearances, see the module).

    Attributes:
        danger_m: d_D, the danger-zone edge [m]: a predicted point whose hull is closer than
            this to an obstacle's surface is penalised. 0.6 m: at the 6° limit (1.03 m/s²) a
            sideways move of the hull's diameter (0.5 m) takes 2·√(0.5/1.03) = 1.4 s, and the
            vehicle reaches about 2 m/s on the thesis' 3 m approach, so the turn must start
            about 3 m ahead: the 2 s preview (4 m at that speed) meets the zone in time, and
            the cost then acts on the predicted points within 0.6 m. The goal of the thesis'
            flight (2 m behind the obstacle, hull clearance 1.59 m) is outside the zone, so the
            penalty never pulls the vehicle off its goal.
        dm_m: d_M, the second edge [m], d_M ≥ d_D (see the module docstring). 0.8 m.
        weight_a: a, the weight of L [cost per metre per predicted point], > 0. The tracking
            cost's pull on one predicted point is 2·q_xy·|p − r| ≈ 2–6 per metre on this flight.
            With 4 the penalty turns the path early and the clearance rows set the closest
            approach (hull 0.15 m from the surface on the thesis' flight); 12 keeps it 0.43 m
            away, with a wider detour (0.87 m instead of 0.58 m sideways).
        penalty_horizon_s: how far ahead L sums the predicted points [s] (Np = round(penalty_horizon_s
            / T) steps, within 1…Hp); None: the whole prediction horizon (the thesis).
        margin_m: the clearance the constraint guarantees [m], 0 ≤ margin < d_D. 0.1 m.
        backoff_m: extra tightening of the constraint rows [m], ≥ 0, for what the position
            model does not see (the attitude loop's lag, the path between ticks). 0.03 m.
        slack_weight: w_σ, quadratic weight of each obstacle's slack [1/m²], > 0. 1e6: a slack
            of 1 cm costs 100, more than the tracking cost of a predicted point 7 m off.
        slack_linear: w_σ1, linear weight of each obstacle's slack [1/m], ≥ 0; it makes the
            penalty exact (σ = 0 whenever the rows are feasible and their multipliers sum to
            less than w_σ1). 1e3.
        constraint_times_s: the prediction times [s] that get a clearance row, strictly
            increasing, within the prediction horizon; at control period T each becomes the step
            round(t / T) (at least 1; times that fall on one step give one row). The default
            covers the first 1.2 s densely near the start, where the plan is most accurate
            (steps 1, 2, 3, 4, 5, 7, 10, 14, 20, 28, 38, 48, 60 at 50 Hz): 13 rows per obstacle.
        tie_break_offset_m: lateral offset [m] below which the vehicle is "on the line" and
            goes round the obstacle's left side (relative to its direction of travel), ≥ 0.
            0.05 m.
        tie_break_deg: γ_min [deg], 0 < γ_min < 90: smallest angle between a normal and the
            line of travel while a side is held. 30°: in front of a head-on obstacle the row's
            edge runs at 60° to the path, a ramp the plan slides along sideways rather than a
            wall across it; the rows are then conservative by at most 1/cos 30° = 1.15 straight
            ahead of or behind the obstacle.
    """

    danger_m: float = knob(0.6, "m", "(0, inf)", doc="d_D: hull-to-surface gap where the danger zone starts")
    dm_m: float = knob(0.8, "m", "(0, inf)", doc="d_M: the second edge of the thesis' cost, at least danger_m")
    weight_a: float = knob(4.0, "1/m", "(0, inf)", doc="a: weight of the obstacle cost L per metre per predicted point")
    penalty_horizon_s: float | None = knob(None, "s", "(0, inf)", doc="how far ahead L sums (none: the whole horizon)")
    margin_m: float = knob(0.1, "m", "[0, inf)", doc="clearance the constraint guarantees; margin + backoff < danger_m")
    backoff_m: float = knob(0.03, "m", "[0, inf)", doc="extra tightening of the clearance rows")
    slack_weight: float = knob(1e6, "1/m²", "(0, inf)", doc="w_σ: quadratic weight of each obstacle's slack")
    slack_linear: float = knob(1e3, "1/m", "[0, inf)", doc="w_σ1: linear weight of each obstacle's slack")
    constraint_times_s: tuple[float, ...] = knob((0.02, 0.04, 0.06, 0.08, 0.1, 0.14, 0.2, 0.28, 0.4, 0.56, 0.76, 0.96, 1.2),
                                                 "s", "(0, 10]", doc="prediction times with a clearance row, increasing")
    tie_break_offset_m: float = knob(0.05, "m", "[0, inf)", doc="lateral offset below which it passes on the left")
    tie_break_deg: float = knob(30.0, "deg", "(0, 90)", doc="γ_min: smallest angle of a normal to the line of travel")

    def __post_init__(self) -> None:
        check_knobs(self, "obstacle-mpc")  # each parameter against its declared kind and bounds
        if self.dm_m < self.danger_m:
            raise ConfigError(
                "obstacle-mpc.dm_m",
                f"expected d_M >= d_D, got d_M = {self.dm_m} m < d_D = {self.danger_m} m "
                "(the cost -a(l_s - d_M) would reward entering the danger zone)",
            )
        if self.margin_m + self.backoff_m >= self.danger_m:
            raise ConfigError(
                "obstacle-mpc.margin_m",
                f"expected margin + backoff < d_D, got {self.margin_m} + {self.backoff_m} m >= d_D = {self.danger_m} m "
                "(the clearance rows are only refreshed inside the danger zone)",
            )
        cs = self.constraint_times_s
        if not isinstance(cs, tuple) or not cs or any(b <= a for a, b in zip(cs, cs[1:])):
            raise ConfigError("obstacle-mpc.constraint_times_s", f"expected a non-empty, strictly increasing tuple of positive times [s], got {cs!r}")

    def steps_at(self, dt_s: float, hp: int) -> tuple[tuple[int, ...], int]:
        """(the constraint rows' steps, Np) at control period ``dt_s`` with prediction horizon Hp."""
        steps = tuple(sorted({max(1, round(t / dt_s)) for t in self.constraint_times_s}))
        if steps[-1] > hp:
            raise ConfigError("obstacle-mpc.constraint_times_s",
                              f"expected times within the prediction horizon ({hp} steps of {dt_s} s), got {self.constraint_times_s[-1]} s")
        npen = hp if self.penalty_horizon_s is None else max(1, round(self.penalty_horizon_s / dt_s))
        if npen > hp:
            raise ConfigError("obstacle-mpc.penalty_horizon_s",
                              f"expected at most the prediction horizon ({hp * dt_s:g} s), got {self.penalty_horizon_s} s")
        return steps, npen


def hull_reach_m(radius_m: float, half_height_m: float, angle_limit_deg: float) -> float:
    """r_hull = r_v + h_v·sin(α_lim): the hull's horizontal reach from its centre [m]."""
    return float(radius_m + half_height_m * math.sin(math.radians(angle_limit_deg)))


@dataclasses.dataclass(frozen=True)
class ObstacleMPCParams(MPCParams):
    """:class:`~mjquad.control.mpc_params.MPCParams` of ``obstacle-mpc``: ``angle_limit_deg`` defaults to
    :data:`THESIS_OBSTACLE_ANGLE_DEG`.
    """

    angle_limit_deg: float = knob_like(MPCParams, "angle_limit_deg", THESIS_OBSTACLE_ANGLE_DEG)


def _split_overrides(overrides: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    mpc_names = {f.name for f in dataclasses.fields(MPCParams)}
    obs_names = {f.name for f in dataclasses.fields(ObstacleParams)}
    unknown = set(overrides) - mpc_names - obs_names
    if unknown:
        raise ConfigError("obstacle-mpc", f"unknown option(s) {sorted(unknown)}; expected fields of MPCParams or ObstacleParams")
    return ({k: v for k, v in overrides.items() if k in mpc_names}, {k: v for k, v in overrides.items() if k in obs_names})
