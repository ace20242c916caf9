"""The simulation loop: physics rate ≠ control rate, held commands, divergence detection.

:class:`Simulation` is the step-by-step API (``reset``, ``step``, the state, the status, the
log so far); :class:`Simulator` flies a whole scenario with it (``mjquad run``). Per control
tick k (t = k·control_dt_s):

1. read every vehicle's state from MuJoCo (:func:`mjquad.dynamics.plant.read_state`) and record it;
2. stop if the run diverged: a MuJoCo warning was raised, the state is not finite, or a
   vehicle left the arena (:class:`ArenaLimits`);
3. update references that depend on other vehicles (formation virtual points), record r(t);
4. call each controller's ``compute`` (or take the command given to ``step``); a returned
   :class:`~mjquad.control.base.Command` is turned into torques and rotor thrusts once and
   **held** for the whole period; a controller's plan (:meth:`~mjquad.control.base.Controller.plan`)
   is recorded;
5. step the physics ``substeps`` times; a controller with an inner loop runs it before every
   physics step (angles and rates from MuJoCo's quaternion and body rates, τ = I·τ̃ + ω×Iω,
   mixer), so its attitude part runs at the physics rate.

Steps 1–3 of tick k+1 end ``step``: after it, the state, the reference and the status are
those at the new time. Everything recorded up to a stop is kept in the :class:`Log`. The loop
never renders: videos are made by replaying ``Log.qpos`` (see :mod:`mjquad.video`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Mapping, Sequence

import mujoco
import numpy as np

from mjquad.control.base import Command, Controller, ControllerContext, Scene
from mjquad.control.threads import single_threaded_blas
from mjquad.dynamics.hover import hover_state
from mjquad.dynamics.mixer import make_mixer
from mjquad.dynamics.plant import STATE_ROW_SIZE, VehicleState, noisy_state, read_state_into
from mjquad.errors import ExitStatus, one_line
from mjquad.model.vehicle import THESIS_ROWS
from mjquad.model.world import World
from mjquad.reference.base import Reference
from mjquad.scenario import Scenario
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances, Realisation, realise
from mjquad.scenario.limits import control_substeps
from mjquad.scenario.timing import Timing
from mjquad.simulation.delays import Delays
from mjquad.simulation.events import WarningSink, warning_text
from mjquad.simulation.log import Log
from mjquad.simulation.prepare import prepare
from mjquad.simulation.status import DEFAULT_ARENA_LIMITS, ArenaLimits, RotorThrusts, Status
from mjquad.simulation.tick import ComputeContext, PhysicsContext, as_controls, compute, step_physics

__all__ = [
    "Simulation",
]


def _finite4(c) -> bool:
    return math.isfinite(c[0] + c[1] + c[2] + c[3])


class Simulation:
    """A flight advanced one control period at a time: the step API.

    Args:
        world: the compiled scene.
        controllers: one per vehicle, in the world's vehicle order; None for a vehicle that is
            always commanded through :meth:`step`.
        references: one per vehicle. A reference with an ``update(t, states)`` method is
            updated at every tick, before the controllers, with the true states of all
            vehicles (a dict name → VehicleState): formation virtual points work this way.
        starts: (x, y, z) [m] of each vehicle at t = 0.
        duration_s: simulated time [s]; the flight is ``completed`` after
            round(duration_s / control_dt_s) ticks.
        control_dt_s: control period [s]; a whole multiple of the model's timestep.
        rng: a generator handed to the controllers at the first reset; later resets (and the
            first when None) give them ``np.random.default_rng(seed)``.
        limits: arena limits.
        disturbances: wind, sensor noise (mismatch and rotor lag are in the compiled model).
        realisation: the wind and noise sequences (:func:`mjquad.scenario.disturbances.realise`) for
            ``seed``; drawn from the seed when not given, and again at a reset with a new seed.
        seed: the flight's seed (controllers' generator, wind and noise).
        timing: control and sensor latency (:class:`~mjquad.scenario.timing.Timing`); None: none.

    Use::

        sim = Simulation.from_scenario("square", controller="pd")
        sim.reset(seed=0)
        while not sim.done:
            sim.step()               # the scenario's controllers; or step([Command(...)])
        log = sim.log()

    After :meth:`reset` and after each :meth:`step`, :attr:`t`, :meth:`state`,
    :meth:`measured_state`, :meth:`reference_position` and :attr:`status` are those of the
    current tick (the one the next ``step`` acts on).
    """

    def __init__(
        self,
        world: World,
        controllers: Sequence[Controller | None],
        references: Sequence[Reference],
        *,
        starts: Sequence[Sequence[float]],
        duration_s: float,
        control_dt_s: float,
        rng: np.random.Generator | None = None,
        limits: ArenaLimits = DEFAULT_ARENA_LIMITS,
        disturbances: Disturbances | None = None,
        realisation: Realisation | None = None,
        seed: int = 0,
        timing: Timing | None = None,
    ):
        self.world = world
        self.model = world.model
        self.data = mujoco.MjData(self.model)
        self.controllers = list(controllers)
        self.references = list(references)
        if len(self.controllers) != len(world.vehicles) or len(self.references) != len(world.vehicles):
            raise ValueError("one controller and one reference per vehicle are required")
        self.names = tuple(p.name for p in world.vehicles)
        self._uncontrolled = [n for n, c in zip(self.names, self.controllers) if c is None]
        self._blas_controllers = [c is not None and c.uses_blas for c in self.controllers]  # see step()
        self.starts = [tuple(float(c) for c in s) for s in starts]
        self.physics_dt_s = float(self.model.opt.timestep)
        self.control_dt_s = float(control_dt_s)
        self.substeps = control_substeps(self.control_dt_s, self.physics_dt_s)
        self.n_ticks = round(duration_s / self.control_dt_s)
        self.limits = limits
        self.mixers = [make_mixer(p) for p in world.vehicles]
        self.disturbances = disturbances or Disturbances()
        self.timing = timing or Timing()
        self.seed = seed
        self._rng_once = rng
        self.realisation = realisation or realise(self.disturbances, seed, self.n_ticks, n_vehicles=len(world.vehicles),
                                                  control_dt_s=self.control_dt_s)
        self._realised_seed = seed
        #: optional hook called after every physics step with (data, step index); for tests
        self.after_step: Callable[[mujoco.MjData, int], None] | None = None
        #: wall time spent in :meth:`step` since the last reset [s]
        self.wall_time_s = 0.0
        self._sink = WarningSink()
        self._reset_done = False
        # fixed per world: addresses, inertia, actuator ranges
        h = world.handles
        m = self.model
        self._cadr = [list(x.ctrl_adr) for x in h]
        # actuator limits (MuJoCo clamps a limited control itself; an unlimited one has none)
        lim = [m.actuator_ctrllimited[c].astype(bool) for c in self._cadr]
        self._ctrl_lo = [np.where(b, m.actuator_ctrlrange[c, 0], -np.inf) for b, c in zip(lim, self._cadr)]
        self._ctrl_hi = [np.where(b, m.actuator_ctrlrange[c, 1], np.inf) for b, c in zip(lim, self._cadr)]
        self.n_actuators = max([4, *(len(c) for c in self._cadr)])  # M: columns of Log.thrust
        gv = np.full(m.ngeom, -1, dtype=int)
        for i, x in enumerate(h):
            gv[list(x.geom_ids)] = i
        self._geom_vehicle = gv.tolist()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_prepared(cls, prep, **kw: Any) -> "Simulation":
        """From a :class:`mjquad.simulation.prepare.Prepared` (its world, controllers, references, seed,
        duration, rates and disturbances); ``kw`` go to the constructor.
        """
        s = prep.scenario
        kw.setdefault("disturbances", s.disturbances)
        kw.setdefault("timing", s.timing)
        kw.setdefault("seed", prep.seed)
        return cls(prep.world, prep.controllers, prep.references, starts=[v.start for v in s.vehicles], duration_s=s.duration_s,
                   control_dt_s=s.control_dt_s, **kw)

    @classmethod
    def from_scenario(cls, scenario, controller: str | None = None, seed: int = 0, *, vehicle: str | None = None, **kw: Any) -> "Simulation":
        """From a built-in scenario's name, a scenario file's path or a
        :class:`~mjquad.scenario.Scenario`, validated and compiled as ``mjquad run`` does
        (:func:`mjquad.simulation.prepare.prepare`); ``controller`` and ``vehicle`` (a built-in name or an
        MJCF file) apply to every vehicle, as on the command line.
        """
        s = scenario if isinstance(scenario, Scenario) else scenarios.load_scenario(str(scenario))
        if vehicle is not None:
            s = dataclasses.replace(s, vehicles=tuple(dataclasses.replace(v, vehicle=vehicle) for v in s.vehicles))
        return cls.from_prepared(prepare(s, controller, seed), **kw)

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, starts: Sequence[Sequence[float]] | None = None) -> "Simulation":
        """Start the flight again: every vehicle in hover at its start, the controllers reset,
        the log cleared, and the state of t = 0 read (and checked, like every tick).

        Args:
            seed: a new seed (the controllers' generator, wind and noise are drawn from it);
                None keeps the current one, so the same flight is flown again.
            starts: new start positions (x, y, z) [m], one per vehicle; None keeps them.

        Returns:
            self.
        """
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
            self.seed = int(seed)
        if self.seed != self._realised_seed:
            self.realisation = realise(self.disturbances, self.seed, self.n_ticks, n_vehicles=len(self.world.vehicles),
                                       control_dt_s=self.control_dt_s)
            self._realised_seed = self.seed
        if starts is not None:
            if len(starts) != len(self.starts):
                raise ValueError(f"starts: expected {len(self.starts)} positions, got {len(starts)}")
            self.starts = [tuple(float(c) for c in s) for s in starts]
        rng = self._rng_once if self._rng_once is not None else np.random.default_rng(self.seed)
        self._rng_once = None
        self.rng = rng
        m, d = self.model, self.data
        world = self.world
        V, K, S = len(world.vehicles), self.n_ticks, self.substeps
        N = K * S
        hover_state(world, d, self.starts)
        self.qpos_initial = d.qpos.copy()
        # the controllers build their matrices single-threaded too: a BLAS call split over worker
        # threads here leaves them spinning for a while after it, and the first ticks of the
        # flight would wait for a core (a stall of one scheduler slice, ≈ 4 ms, seen on 2 cores)
        failed = ""
        with single_threaded_blas():
            for i, (name, c, p) in enumerate(zip(self.names, self.controllers, world.vehicles)):
                if c is not None and not failed:
                    try:
                        c.reset(ControllerContext(p, self.control_dt_s, self.physics_dt_s, world.obstacles, rng,
                                                  scene=Scene(world, d, i)))
                    except (Exception, SystemExit) as e:  # the flight is recorded as failed at t = 0, not lost
                        failed = f"{name}: reset raised {type(e).__name__}: {one_line(str(e))}"
        plan_h = [int(c.plan_steps(ControllerContext(p, self.control_dt_s, self.physics_dt_s, world.obstacles))) if c is not None else 0
                  for c, p in zip(self.controllers, world.vehicles)]
        H = max(plan_h, default=0)
        M = self.n_actuators
        # buffers: K + 1 control rows (the state after the last tick is read too, not logged)
        self._t = np.zeros(K + 1)
        self._state_log = np.zeros((K + 1, V, STATE_ROW_SIZE))
        self._ref = np.zeros((K + 1, V, 3))
        self._thr = np.zeros((K, V, M))
        self._qpos_log = np.zeros((N, m.nq))
        self._ctrl_log = np.zeros((N, m.nu))
        self._sat_log = np.zeros((N, V), dtype=bool)
        self._plan_log = np.full((K, V, H, 3), np.nan) if H else None
        self._compute_time = np.zeros((K, V))
        self.contacts: list = []
        self._active_pairs: set = set()
        self._status = Status.RUNNING
        self._over = False  # self._status.done, kept as a plain bool for the loop
        self.message = ""
        self.k = 0  # the current tick (the next step acts on it)
        self.n = 0  # physics steps done
        self._states: dict[str, VehicleState] = {}
        self._state_list: list[VehicleState] = []
        self._meas: list[VehicleState | None] = [None] * V
        self._noise_on = self.disturbances.noise_on
        # the delays of a [timing] table (None without one: this flight's loop is the plain one)
        self._delays = (Delays(self.timing, self.physics_dt_s, K, S, ctrl_cols=self._cadr, ctrl0=d.ctrl,
                               qpos0=self.qpos_initial, qvel0=d.qvel) if self.timing.any_on else None)
        # the controllers see a measured state, not the true one: sensor noise or latency
        self._sensed = self._noise_on or (self._delays is not None and self._delays.sensor_steps > 0)
        sink = self._sink
        sink.messages.clear()
        warn = d.warning.number  # a persistent view of MuJoCo's warning counters
        self._warn_total = sum(warn.tolist())
        params = world.vehicles
        handles = world.handles
        controllers = self.controllers
        inner_idx = [i for i, c in enumerate(controllers) if c is not None and c.inner_loop]
        self._plan_idx = [i for i in range(V) if plan_h[i] > 0]
        qadr, vadr = [x.qpos_adr for x in handles], [x.qvel_adr for x in handles]
        inertia = [p.inertia_for_plant for p in params]
        mix = [mx.mix for mx in self.mixers]
        four = [len(c) == 4 for c in self._cadr]  # the common case, unrolled
        # per vehicle with an inner loop, what its physics-rate step reads: its index, where its
        # quaternion and body rates sit in qpos/qvel, its inner loop, inertia, mixer, controls
        inner = [(i, qadr[i] + 3, vadr[i] + 3, controllers[i].inner, inertia[i], mix[i], self._cadr[i], four[i])
                 for i in inner_idx]
        self._inner = inner
        self._hot_observe = (
            warn, V, self.names, qadr, vadr,
            [p.com_m if any(p.com_m) else None for p in params],
            self.references, [r.update for r in self.references if r.follows_states],
            d.qpos, d.qvel,  # persistent views into MjData
            self.limits.half_extent_m, self.limits.z_min_m, self.limits.z_max_m,
            self._t, self._state_log, self._ref,
        )
        self._hot_compute = ComputeContext(
            V, S, self.names, self._cadr, four, inertia, mix, controllers, self.references,
            d.ctrl,  # a persistent view into MjData
            self._sensed,
            self._state_log, self._thr, self._sat_log, self._plan_log, self._plan_idx, self._compute_time,
        )
        self._hot_physics = PhysicsContext(
            m, d, V, S, vadr,
            d.qpos, d.qvel, d.ctrl, memoryview(d.ctrl), d.xfrc_applied,  # persistent views into MjData
            self.disturbances.wind_on, self.realisation.wind_mps,
            [self.disturbances.drag_nspm(p.mass_kg) for p in params],  # drag coefficient [N s/m] per vehicle
            [x.core_body_id for x in handles],  # the body carrying the mass (its COM)
            self._thr, self._qpos_log, self._ctrl_log, self._sat_log, self.contacts, self._active_pairs,
        )
        self._reset_done = True
        mujoco.set_mju_user_warning(sink)
        try:
            self._observe()
        finally:
            mujoco.set_mju_user_warning(None)
        if failed and not self._over:
            self._status, self._over = Status.CONTROLLER_FAILED, True
            self.message = f"t = 0.000 s: {failed}"
        self.wall_time_s = 0.0
        return self

    # ------------------------------------------------------------------ stepping
    def step(self, commands=None) -> Status:
        """Advance one control period; returns the :attr:`status` at the new time.

        Args:
            commands: None: every vehicle's controller. Otherwise one entry per vehicle (a
                sequence in the world's vehicle order, or a mapping name → entry; for one
                vehicle a bare entry): None (its controller), a
                :class:`~mjquad.control.base.Command` (u [N], τ̃φ, τ̃θ, τ̃ψ [rad/s²]) or any 4
                numbers, held over the physics steps of the period (torques τ = I·τ̃ + ω×Iω
                from the rates at the tick, then the mixer), or :class:`RotorThrusts`.

        Raises:
            RuntimeError: the flight is over (:attr:`done`) or was never reset.
            ValueError: a command that is not finite or has the wrong length.
            KeyboardInterrupt: re-raised after the flight is marked ``interrupted`` (the tick in
                progress is dropped from the log).
        """
        if not self._reset_done:
            raise RuntimeError("reset() the simulation before step()")
        if self._over:
            raise RuntimeError(f"the flight is over ({self._status.value}{': ' + self.message if self.message else ''}); reset() it")
        if commands is not None:
            cmds = self._commands(commands)
        elif self._uncontrolled:
            raise ValueError(f"commands: {', '.join(self._uncontrolled)} ha{'s' if len(self._uncontrolled) == 1 else 've'} "
                             "no controller; give a command for each")
        else:
            cmds = None
        # a controller that uses BLAS computes in this tick: on one BLAS thread, as in fly (a few µs)
        blas_on = self._blas_controllers
        blas = single_threaded_blas(any(blas_on) if cmds is None else any(b and e is None for b, e in zip(blas_on, cmds)))
        t0 = time.perf_counter()
        mujoco.set_mju_user_warning(self._sink)
        try:
            with blas:
                self._act(cmds)
            if not self._over:
                self._observe()
        except KeyboardInterrupt:
            self._interrupted()
            raise
        finally:
            mujoco.set_mju_user_warning(None)
            self.wall_time_s += time.perf_counter() - t0
        return self.status

    def fly(self, on_tick: Callable[[int], None] | None = None) -> Status:
        """:meth:`step` with the scenario's controllers until the flight is over (the same
        ticks, the warning handler installed once); ``on_tick(k)`` after each tick, k the ticks
        done. Returns the final :attr:`status`; an interrupt is handled as by ``step``.
        """
        if not self._reset_done:
            raise RuntimeError("reset() the simulation before fly()")
        if self._uncontrolled:
            raise ValueError(f"fly: {', '.join(self._uncontrolled)} ha{'s' if len(self._uncontrolled) == 1 else 've'} no "
                             "controller; step() it with commands")
        act, observe = self._act, self._observe
        t0 = time.perf_counter()
        mujoco.set_mju_user_warning(self._sink)
        try:
            with single_threaded_blas():  # the controllers' small matrices: no BLAS worker threads
                while not self._over:
                    act(None)
                    if not self._over:
                        observe()
                    if on_tick is not None:
                        on_tick(self.k)
        except KeyboardInterrupt:
            self._interrupted()
            raise
        finally:
            mujoco.set_mju_user_warning(None)
            self.wall_time_s += time.perf_counter() - t0
        return self.status

    def inner_failed(self, i: int, n: int, what: str) -> None:
        """Vehicle i's inner loop failed before physics step n of the current tick: the flight
        stops as ``controller_failed`` with the steps done kept (called by step 5).
        """
        self._status, self._over = Status.CONTROLLER_FAILED, True
        self.message = f"t = {n * self.physics_dt_s:.3f} s: {self.names[i]}: {what}"
        self.n = n

    def _interrupted(self) -> None:
        self._status, self._over = Status.INTERRUPTED, True
        self.message = f"interrupted at t = {self.data.time:.3f} s"
        self.n = self.k * self.substeps  # keep whole ticks only: the tick in progress is dropped

    def _commands(self, commands) -> list:
        """Per-vehicle entries (None, a Command, RotorThrusts), checked."""
        V = len(self.names)
        tc = type(commands)
        if tc is Command and V == 1 and _finite4(commands):  # the common cases, quickly
            return [commands]
        if tc is list and len(commands) == V and all(type(e) is Command and _finite4(e) for e in commands):
            return commands
        if isinstance(commands, Mapping):
            unknown = set(commands) - set(self.names)
            if unknown:
                raise ValueError(f"commands: unknown vehicle(s) {sorted(unknown)}; expected {list(self.names)}")
            entries = [commands.get(n) for n in self.names]
        elif V == 1 and isinstance(commands, (Command, RotorThrusts)):
            entries = [commands]
        else:
            entries = list(commands)
            if len(entries) != V:
                raise ValueError(f"commands: expected one entry per vehicle ({V}), got {len(entries)}")
        out = []
        for i, e in enumerate(entries):
            if e is None:
                if self.controllers[i] is None:
                    raise ValueError(f"commands[{i}]: {self.names[i]} has no controller; a command is required")
                out.append(None)
            elif isinstance(e, RotorThrusts):
                f = as_controls(e, len(self._cadr[i]))  # the check a controller's RotorThrusts gets
                if type(f) is str:
                    raise ValueError(f"commands[{i}]: {f}")
                out.append(f)
            else:
                try:
                    u = [float(x) for x in e]
                except TypeError:
                    raise ValueError(f"commands[{i}]: expected a Command, RotorThrusts or None, got {e!r}") from None
                if len(u) != 4 or not all(math.isfinite(x) for x in u):
                    raise ValueError(f"commands[{i}]: expected 4 finite numbers (u [N], angular accelerations [rad/s^2]), got {u}")
                out.append(Command(*u))
        return out

    def _observe(self) -> None:
        """Steps 1-3 of the current tick k: read the states, check them, update the references."""
        (warn, V, names, qadr, vadr, coms, references, updaters, qpos_v, qvel_v, hx, zlo, zhi, t_arr, state_log,
         ref) = self._hot_observe
        k = self.k
        t = k * self.control_dt_s
        t_arr[k] = t
        # -- 1. states
        ql = qpos_v.tolist()
        vl = qvel_v.tolist()
        states = {}
        slist = []
        row = state_log[k]
        for i in range(V):
            st = read_state_into(ql, vl, qadr[i], vadr[i], row[i], coms[i])
            states[names[i]] = st
            slist.append(st)
        self._states = states
        self._state_list = slist
        if self._sensed:
            self._meas = [None] * V
        # -- 2. divergence
        bad, kind = "", Status.DIVERGED
        if sum(warn.tolist()) != self._warn_total:
            bad = warning_text(self.data, self._sink)
        else:
            isfinite = math.isfinite
            for i in range(V):
                a0, b0 = qadr[i], vadr[i]
                x, y, z = ql[a0], ql[a0 + 1], ql[a0 + 2]
                if not isfinite(x + y + z + sum(ql[a0 + 3 : a0 + 7]) + sum(vl[b0 : b0 + 6])):
                    bad = f"{names[i]}: non-finite state"
                    break
                if abs(x) > hx or abs(y) > hx or z < zlo or z > zhi:
                    bad, kind = f"{names[i]} left the arena at ({x:.2f}, {y:.2f}, {z:.2f}) m", Status.LEFT_ARENA
                    break
        if bad:
            self._status, self.message = kind, f"t = {t:.3f} s: {bad}"
            self._over = True
            return
        # -- 3. references
        for upd in updaters:
            upd(t, states)
        r = ref[k]
        for i in range(V):
            r[i] = references[i].position(t)
        if k == self.n_ticks:
            self._status, self._over = Status.COMPLETED, True

    def _act(self, cmds: list | None) -> None:
        """Steps 4-5 of the current tick: controllers or commands, then the physics steps."""
        inner = self._inner
        if cmds is not None:
            inner = [e for e in inner if cmds[e[0]] is None]
        failed = compute(self, cmds)
        if failed:
            self._status, self._over = Status.CONTROLLER_FAILED, True
            self.message = f"t = {self.k * self.control_dt_s:.3f} s: {failed}"
            return
        step_physics(self, inner)

    # ------------------------------------------------------------------ access
    @property
    def exit_status(self) -> ExitStatus:
        """The run's exit status so far (:attr:`Status.exit_status` of the flight's state)."""
        return self._status.exit_status

    @property
    def status(self) -> Status:
        """:class:`Status` at the current tick (``collided`` once a vehicle has touched anything)."""
        if self._status is Status.RUNNING and self.contacts:
            return Status.COLLIDED
        return self._status

    @property
    def done(self) -> bool:
        """True when the flight is over: completed, diverged, left the arena, a controller
        failed, or interrupted.
        """
        return self._over

    @property
    def t(self) -> float:
        """Time of the current tick [s] (k·control_dt_s)."""
        return self.k * self.control_dt_s

    def _index(self, vehicle: int | str) -> int:
        return self.names.index(vehicle) if isinstance(vehicle, str) else int(vehicle)

    def state(self, vehicle: int | str = 0) -> VehicleState:
        """The true state of a vehicle (index or name) at the current tick (read-only arrays)."""
        return self._state_list[self._index(vehicle)]

    def measured_state(self, vehicle: int | str = 0) -> VehicleState:
        """What the controllers see at the current tick: the true state, of the scenario's sensor
        latency ago (:mod:`mjquad.scenario.timing`), plus its sensor noise (the true state when
        there is neither).
        """
        i = self._index(vehicle)
        if not self._sensed:
            return self._state_list[i]
        s = self._meas[i]
        if s is None:
            dl = self._delays
            s = self._state_list[i] if dl is None or not dl.sensor_steps else dl.delayed_state(self, i)
            if self._noise_on:
                s = noisy_state(s, self.realisation.noise[min(self.k, self.n_ticks - 1), i])
            self._meas[i] = s
        return s

    @property
    def states(self) -> tuple[VehicleState, ...]:
        """True states of every vehicle at the current tick."""
        return tuple(self._state_list)

    def reference_position(self, vehicle: int | str = 0) -> np.ndarray:
        """r(t) [m] of a vehicle at the current tick (a copy)."""
        return self._ref[min(self.k, self.n_ticks), self._index(vehicle)].copy()

    @property
    def compute_time_s(self) -> np.ndarray:
        """Wall time of each controller's compute per recorded tick [s] (K, V); not part of the Log."""
        return self._compute_time[: self._ticks_recorded()]

    def _ticks_recorded(self) -> int:
        """Rows of the log: the ticks acted on, and the tick where a divergence or a controller
        failure stopped the flight (its state shows what went wrong).
        """
        k = self.k
        if (self._status in (Status.DIVERGED, Status.LEFT_ARENA) and k < self.n_ticks) or self._status is Status.CONTROLLER_FAILED:
            return k + 1
        return k

    def log(self) -> Log:
        """The :class:`Log` so far (the whole flight once :attr:`done`). Its arrays view the
        simulation's buffers, which the next :meth:`reset` replaces (so a log stays valid).
        """
        if not self._reset_done:
            raise RuntimeError("reset() the simulation before log()")
        kk, n = self._ticks_recorded(), self.n
        V = len(self.names)
        thr = self._thr[:kk]
        mats = np.zeros((V, 4, self.n_actuators))
        for i, mx in enumerate(self.mixers):  # the log's command is (u, τψ, τθ, τφ) (mjquad.simulation.log)
            mats[i, :, : mx.matrix.shape[1]] = mx.matrix[list(THESIS_ROWS)]
        cmd = np.einsum("kvf,vcf->kvc", thr, mats) if V else thr
        sl = self._state_log[:kk]
        wind_on, noise_on = self.disturbances.wind_on, self.disturbances.noise_on
        return Log(
            vehicle_names=self.names,
            physics_dt_s=self.physics_dt_s,
            control_dt_s=self.control_dt_s,
            t=self._t[:kk],
            pos=sl[:, :, 0:3].copy(),
            vel=sl[:, :, 3:6].copy(),
            euler=sl[:, :, 6:9].copy(),
            euler_rates=sl[:, :, 9:12].copy(),
            ref=self._ref[:kk],
            command=cmd,
            thrust=thr,
            t_phys=self.physics_dt_s * np.arange(1, n + 1),
            qpos=self._qpos_log[:n],
            ctrl=self._ctrl_log[:n],
            saturated=self._sat_log[:n],
            contacts=list(self.contacts),
            exit_status=self._status.exit_status,
            message=self.message,
            qpos_initial=self.qpos_initial,
            wind_mps=self.realisation.wind_mps[:kk].copy() if wind_on else None,
            sensor_noise=self.realisation.noise[:kk].copy() if noise_on else None,
            plan=self._plan_log[:kk] if self._plan_log is not None else None,
            control_delay_steps=self._delays.tick_steps[:kk].copy() if self._delays is not None else None,
        )

    @property
    def timing_stats(self) -> dict | None:
        """The delays applied so far (metrics.json ``timing``), None without a ``[timing]`` table."""
        return None if self._delays is None else self._delays.stats(self._ticks_recorded())
