"""The controller plugin interface.

A controller closes the loop for **one** vehicle. The simulation loop calls, in this order:

1. ``reset(ctx)`` once before the flight: binds the controller to the vehicle
   (:class:`ControllerContext`: its parameters read back from the MJCF, the control period,
   the physics step, the obstacles, a seeded random generator). Clears all internal state.
2. ``compute(t, state, ref)`` at every control tick (t = k·control_dt_s, k = 0, 1, …) with the
   vehicle's measured :class:`~mjquad.dynamics.plant.VehicleState` and its
   :class:`~mjquad.reference.base.Reference` (which may be read ahead). It returns either a
   :class:`Command` — held (zero-order hold) until the next tick —, :class:`RotorThrusts`
   (the actuators' controls, bypassing the mixer, held likewise), or ``None`` when the
   controller has an inner loop (``inner_loop = True``).
3. If ``inner_loop`` is True, ``inner(phi, theta, psi, dphi, dtheta, dpsi)`` at **every
   physics step** (including the one right after ``compute``), with the Euler angles [rad] and
   their rates [rad/s] as plain floats; it returns (u, τ̃φ, τ̃θ, τ̃ψ). Keep it lean: it is the
   hot path of the simulation.
Before all of these, ``prepare`` calls ``check(ctx)`` once per vehicle: a configuration that
cannot fly that vehicle is a ConfigError there (the default accepts any).

4. ``plan()`` after each ``compute``, when ``plan_steps(ctx)`` > 0: the positions the
   controller predicts for its vehicle, recorded in the log (``Log.plan``).
5. ``stats()`` once after the flight: a JSON-serialisable dict that goes into
   ``metrics.json`` under ``solver`` (MPCs report solve counts and times).

Units: u is the total thrust [N]; τ̃ = (τ̃φ, τ̃θ, τ̃ψ) are angular accelerations [rad/s²] about
body x, y, z, which the plant turns into torques τ = I·τ̃ + ω × (I·ω) (docs/models.md#plant-interface).

Write your own controller by subclassing :class:`Controller` and registering it (see
``mjquad/control/__init__.py``), in mjquad or, through the ``mjquad.controllers`` entry-point
group, in another installed package.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any, ClassVar, NamedTuple, Sequence

import numpy as np

from mjquad.dynamics.envelope import LINEAR_MODEL_TILT_DEG
from mjquad.dynamics.plant import VehicleState
from mjquad.errors import ConfigError
from mjquad.model.vehicle import VehicleParams
from mjquad.reference.base import Reference
from mjquad.scenario import BoxObstacle, Obstacle

__all__ = [
    "DangerZone",
    "Scene",
    "Command",
    "RotorThrusts",
    "ControllerContext",
    "Controller",
    "require_cylinders",
]


class DangerZone(NamedTuple):
    """A zone about an obstacle where a controller changes its behaviour (drawn on the plan views).

    Attributes:
        symbol: its name in the controller's documentation (``d_D``).
        edge_m: the distance [m] from the vehicle's hull to the obstacle's surface that defines it.
        centre_radius_m: the distance [m] from the obstacle's axis to the vehicle's centre where
            the hull is at ``edge_m``.
    """

    symbol: str
    edge_m: float
    centre_radius_m: float


class Command(NamedTuple):
    """Total thrust u [N] and angular-acceleration command τ̃ [rad/s²] about body x, y, z."""

    thrust_n: float
    acc_phi: float
    acc_theta: float
    acc_psi: float


class RotorThrusts(NamedTuple):
    """A command of a vehicle's actuator controls, bypassing the mixer: rotor thrusts [N] in the
    allocation's column order (a wrench vehicle: thrust [N] and moments [N m]). Values outside
    an actuator's ``ctrlrange`` are clipped to it (and the step counts as saturated).
    """

    controls: Sequence[float]


class Scene(NamedTuple):
    """The composed MuJoCo scene as the simulation runs it, for a controller that plans on the
    simulator itself (``mppi[backend=mujoco]``).

    Attributes:
        world: the compiled scene (:class:`mjquad.model.world.World`: its mjcf root, model,
            vehicles, handles, obstacles).
        data: the simulation's live ``MjData``: the state of every vehicle at the tick. Read it,
            never write it.
        index: this vehicle's index in ``world.handles``.
    """

    world: Any
    data: Any
    index: int


@dataclasses.dataclass(frozen=True)
class ControllerContext:
    """What a controller learns about its vehicle and the run at ``reset``.

    Attributes:
        params: the vehicle's physical parameters (from the compiled MJCF).
        control_dt_s: control period [s].
        physics_dt_s: physics step [s].
        obstacles: the scenario's obstacles, cylinders and boxes (the same objects MuJoCo collides with).
        rng: seeded random generator (the run's seed).
        scene: the composed scene and the simulation's live data (:class:`Scene`), or None
            (a context made outside a simulation).
    """

    params: VehicleParams
    control_dt_s: float
    physics_dt_s: float
    obstacles: tuple[Obstacle | BoxObstacle, ...] = ()
    rng: np.random.Generator = dataclasses.field(default_factory=lambda: np.random.default_rng(0))
    scene: Scene | None = dataclasses.field(default=None, compare=False)


class Controller(abc.ABC):
    """Base class of controller plugins (see the module docstring for the call order)."""

    #: Registered name (set by the registry decorator).
    name: ClassVar[str] = ""
    #: True if ``inner`` must be called at every physics step.
    inner_loop: ClassVar[bool] = False
    #: True if ``reset``/``compute`` multiply or factor matrices (numpy's ``@``, solvers): the
    #: step API then computes the tick on one BLAS thread (:func:`mjquad.control.threads.single_threaded_blas`,
    #: a few µs per tick). False for a law of scalar arithmetic, which that would only slow down.
    uses_blas: ClassVar[bool] = True
    #: True for a law designed on the model linearised at hover (tilt ≈ a/g), which
    #: :meth:`tilt_limits` then bounds at :data:`~mjquad.dynamics.envelope.LINEAR_MODEL_TILT_DEG`.
    hover_linear: ClassVar[bool] = False
    #: The user-facing parameters: a frozen dataclass whose fields are declared with
    #: :func:`mjquad.control.params.knob` (unit, bounds, doc), or a tuple of them passed to the
    #: constructor in that order; None: no parameters (the constructor is called without
    #: arguments). :func:`mjquad.control.create` builds the controller from them.
    Params: ClassVar[type | tuple[type, ...] | None] = None

    @abc.abstractmethod
    def reset(self, ctx: ControllerContext) -> None:
        """Bind to a vehicle and clear all internal state."""

    @abc.abstractmethod
    def compute(self, t: float, state: VehicleState, ref: Reference) -> Command | RotorThrusts | None:
        """Control-tick update; a held Command (or RotorThrusts), or None for an inner-loop controller."""

    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        """Physics-rate attitude update (only if ``inner_loop``)."""
        raise NotImplementedError(f"{type(self).__name__} has no inner loop")

    def stats(self) -> dict[str, Any]:
        """Per-flight statistics for ``metrics.json`` (``solver``)."""
        return {}

    def check(self, ctx: ControllerContext) -> None:
        """Whether this controller, as configured, can fly the vehicle and rates of ``ctx`` (its
        ``rng`` is not the flight's): called by :func:`~mjquad.simulation.prepare.prepare` for
        each vehicle before anything flies, so a misfit is a :class:`~mjquad.errors.ConfigError`
        (exit 2, nothing written) rather than a failure at reset. The default accepts any.
        """
        return None

    @property
    def angle_limit_deg(self) -> float | None:
        """The bound on the commanded roll and pitch [deg] (the angle figures draw it), as flown
        after :meth:`reset` or as requested before; None (the default): the law has none.
        """
        return None

    @property
    def tilt_limit_deg(self) -> float | None:
        """The largest tilt (body z to world z) the law commands [deg], as flown after
        :meth:`reset` or as requested before; None: no bound. The default reads
        :attr:`angle_limit_deg` as a bound a on roll and on pitch, whose corner is the tilt
        acos(cos² a); a law that bounds the tilt itself overrides this.
        """
        a = self.angle_limit_deg
        return None if a is None else math.degrees(math.acos(math.cos(math.radians(a)) ** 2))

    def tilt_limits(self) -> tuple[tuple[str, float], ...]:
        """The tilts [deg] beyond which this controller cannot follow a reference, each with what
        sets it (``prepare`` warns when a trajectory needs more, naming the first time): by
        default its :attr:`angle_limit_deg` (a bound per axis, so a reference tilted along one axis
        meets it), and for a law built on the hover-linear model (:attr:`hover_linear`) also
        :data:`~mjquad.dynamics.envelope.LINEAR_MODEL_TILT_DEG`.
        """
        out = []
        if self.angle_limit_deg is not None:
            out.append(("its angle bound", float(self.angle_limit_deg)))
        if self.hover_linear:
            out.append(("its hover-linear model", LINEAR_MODEL_TILT_DEG))
        return tuple(out)

    def danger_zones(self, obstacle: Obstacle) -> tuple[DangerZone, ...]:
        """The zones about ``obstacle`` where this controller changes its behaviour (the plan
        views draw them); () (the default): none.
        """
        return ()

    def planned_positions(self) -> tuple[float, float, np.ndarray] | None:
        """The controller's own prediction of its vehicle's future, if it has one.

        Returns (t0 [s], dt [s], positions (n, 3) [m], world frame) with positions[i] the
        predicted position at t0 + (i + 1)·dt, as planned at the last ``compute``; or None.
        A formation follower's reference uses its target's plan as the preview of the virtual
        point (docs/controllers.md#leader-follower-formation).
        """
        return None

    def plan_steps(self, ctx: ControllerContext) -> int:
        """How many predicted positions :meth:`plan` returns for a vehicle bound by ``ctx``
        (known before ``reset``, so the log can hold them); 0 (the default): no plan.
        """
        return 0

    def sampled_rollouts(self) -> tuple[tuple[float, np.ndarray, np.ndarray], ...]:
        """For a sampling planner: snapshots (t [s], best rollout (H, 3), a few sampled rollouts
        (n, H, 3)) [m], world frame, kept at some ticks of the flight, which the plan figure draws;
        () (the default): none.
        """
        return ()

    def plan(self) -> np.ndarray | None:
        """The positions [m] (n, 3), world frame, that the last ``compute`` predicted for its
        vehicle, row i at t + (i + 1)·control_dt_s; None when the controller has no plan (the
        default). n is at most :meth:`plan_steps`. The simulation records it in ``Log.plan``.
        """
        return None


def require_cylinders(ctx: ControllerContext, controller: str) -> None:
    """For a controller whose model of the obstacles is vertical cylinders only (its ``check``):
    a one-line ConfigError naming ``controller`` and the first obstacle of another shape, so that
    a scenario it cannot see is refused before anything flies (exit 2, nothing written) instead of
    flown into a box it does not know of.
    """
    for k, o in enumerate(ctx.obstacles):
        if o.shape != "cylinder":
            raise ConfigError(controller, f"models vertical cylinders only, and obstacles[{k}] is a {o.shape}; "
                                          f"fly a scenario with boxes with mppi or predictive-sampling")
