"""The cluttered benchmark's course: ``gates``, three rectangular gates to be flown through in
order, each a frame of four thin boxes about an opening sized from the hull, at different
heights and yaws (docs/benchmark.md#the-gates).

**A gate** (:func:`gate_frame`): a square opening of :data:`GATE_OPENING_M` on a side in a
vertical plane, framed by four bars of square section :data:`GATE_BAR_M` (a post on either side,
a bar above and one below, the horizontal ones spanning the posts too): boxes, as MuJoCo collides
with them. The opening is three hull diameters of the AR.Drone, the default vehicle (2 × 0.26 m
× 3 = 1.56 m: the forest's corridor, a hull's diameter free on either side of a centred hull),
rounded up to the next 0.1 m; square, because a tilted hull reaches up and down as far as it
reaches sideways (at 25° of tilt, 0.26 m sideways and 0.15 m up or down), and a planner's
altitude error is no smaller than its lateral one. The frame floats: a gate is a frame, not a
wall on legs, so nothing stands on the floor between the gates.

**The course** (:data:`GATES_M`): three gates 2.5 m apart along x, alternately 1 m to either side,
their opening centres at 1.0, 1.8 and 1.3 m (the start's hover altitude, then 0.8 m up and 0.5 m
down again: every gate at another height), each turned to face the way between its neighbours
(yaws −20°, +30°, −30°: every gate at another yaw), from the start (:data:`GATES_START_M`) to the
goal (:data:`GATES_GOAL_M`) 9 m away, both at the hover altitude.

**The reference** (:func:`course_waypoints`): the minimum-snap trajectory
(:class:`~mjquad.reference.trajectories.MinimumSnap`, at rest at both ends) through, for each
gate in order, a point :data:`GATE_APPROACH_M` before its centre along its normal, the centre,
and a point as far behind it, then the goal: between the approach and the exit points the curve
is nearly straight along the normal, so it crosses every gate square to its plane, at its centre.
Its mean speed :data:`GATES_SPEED_MPS` keeps it at or below the sampling planners' 1 m/s
cruise speed within :data:`GATE_APPROACH_M` of every gate (tests/test_gates.py checks it there);
on the longer legs between the gates it peaks at about 1.24 m/s, where the planners' speed cost
holds them a little behind it. A vehicle succeeds when it passes every gate
in order, touches nothing and reaches the goal (:func:`mjquad.flight.metrics.success`); the
reference is the guide, not the score.
"""

from __future__ import annotations

import math

from mjquad.scenario.geometry import BoxObstacle, Gate

__all__ = [
    "GATE_HULL_RADIUS_M",
    "GATE_OPENING_M",
    "GATE_BAR_M",
    "GATE_APPROACH_M",
    "GATES_START_M",
    "GATES_GOAL_M",
    "GATES_M",
    "GATES_SPEED_MPS",
    "gate_frame",
    "course_gates",
    "course_obstacles",
    "course_waypoints",
]

#: The hull radius the openings are sized for [m]: the AR.Drone's (the default vehicle, read from
#: its MJCF: 0.26 m; tests/test_gates.py checks they agree).
GATE_HULL_RADIUS_M = 0.26
#: The opening's width and height [m]: three hull diameters (1.56 m), rounded up to 0.1 m.
GATE_OPENING_M = math.ceil(10.0 * 3 * 2 * GATE_HULL_RADIUS_M) / 10.0
#: The side of the frame's square bars [m]: thin beside the opening (a sixteenth of it) and as
#: deep along the normal, so that crossing the frame's plane takes a tenth of a metre of path.
GATE_BAR_M = 0.1
#: The approach and exit points' distance from a gate's centre along its normal [m]: the bar's
#: half-depth (0.05 m), the hull's radius (0.26 m) and the 0.3 m the sampling planners keep from
#: every surface (their barrier's margin), 0.61 m, rounded to 0.6 m: from there on the reference
#: runs straight through the gate, and before it a hull on the reference is clear of the frame's
#: plane.
GATE_APPROACH_M = 0.6
#: Start and goal [m]: the forest's, at the hover altitude.
GATES_START_M = (-4.5, 0.0, 1.0)
GATES_GOAL_M = (4.5, 0.0, 1.0)
#: The gates, in the order they are flown: the opening's centre (x, y, z) [m] and the yaw [deg]
#: of the direction it is flown through (module docstring).
GATES_M = (
    ((-2.5, -1.0, 1.0), -20.0),
    ((0.0, 1.0, 1.8), 30.0),
    ((2.5, -1.0, 1.3), -30.0),
)
#: The reference's mean speed [m/s] (its segments' straight lengths over it; module docstring).
GATES_SPEED_MPS = 0.7


def gate_frame(g: Gate, bar_m: float = GATE_BAR_M) -> tuple[BoxObstacle, ...]:
    """The four bars about ``g``'s opening (module docstring): the posts either side, then the
    bars above and below (which span the posts, so the corners are closed), each turned by the
    gate's yaw; the bars' section is ``bar_m`` × ``bar_m`` [m].
    """
    h = bar_m / 2.0
    post = (h, h, g.height / 2.0)
    bar = (h, g.width / 2.0 + bar_m, h)
    return (
        BoxObstacle(g.point(0.0, g.width / 2.0 + h), post, g.yaw_deg),
        BoxObstacle(g.point(0.0, -(g.width / 2.0 + h)), post, g.yaw_deg),
        BoxObstacle(g.point(0.0, 0.0, g.height / 2.0 + h), bar, g.yaw_deg),
        BoxObstacle(g.point(0.0, 0.0, -(g.height / 2.0 + h)), bar, g.yaw_deg),
    )


def course_gates() -> tuple[Gate, ...]:
    """The course's gates (:data:`GATES_M`), each with the square opening :data:`GATE_OPENING_M`."""
    return tuple(Gate(c, yaw, GATE_OPENING_M, GATE_OPENING_M) for c, yaw in GATES_M)


def course_obstacles(gates) -> tuple[BoxObstacle, ...]:
    """Every gate's frame, in the gates' order (four boxes each)."""
    return tuple(b for g in gates for b in gate_frame(g))


def course_waypoints(gates, goal=GATES_GOAL_M, approach_m: float = GATE_APPROACH_M) -> tuple[tuple[float, float, float], ...]:
    """The reference's waypoints after the start: per gate its approach point, its centre and its
    exit point (``approach_m`` [m] along its normal before and behind the centre), then ``goal``.
    """
    out = []
    for g in gates:
        out += [g.point(-approach_m), tuple(float(c) for c in g.center), g.point(approach_m)]
    return (*out, tuple(float(c) for c in goal))
