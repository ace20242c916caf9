"""The log of a flight: what a run recorded, at the control rate and at the physics rate, on
disk as ``log.npz``; and the log's size, checked before a flight.
"""

from __future__ import annotations

import dataclasses
import math
import stat
import zipfile
from pathlib import Path
from typing import Sequence

import numpy as np

from mjquad.control.base import Controller, ControllerContext
from mjquad.errors import ConfigError, ExitStatus, one_line
from mjquad.files import atomic_path
from mjquad.model.world import World
from mjquad.scenario.limits import MAX_LOG_BYTES
from mjquad.scenario.limits import log_size_bytes as arrays_bytes

__all__ = [
    "Log",
    "log_size_bytes",
    "check_log_size",
    "check_log_shapes",
]


@dataclasses.dataclass
class Log:
    """Everything a run recorded. Control-rate arrays have K rows, physics-rate arrays N rows.

    Control rate (index k, time ``t[k]`` [s]); V = number of vehicles:
        pos, vel [m, m/s] (K, V, 3) world frame; euler [rad], euler_rates [rad/s] (K, V, 3),
        order (φ, θ, ψ); ref [m] (K, V, 3) reference position; command (K, V, 4) the wrench
        applied right after the tick, (u [N], τψ, τθ, τφ [N m]) (the thesis' order, unlike the allocation and
        the mixer: mjquad.model.vehicle.THESIS_ROWS); thrust (K, V, M) the actuator
        controls applied right after the tick (rotor thrusts f1…fm [N], or a wrench vehicle's
        thrust [N] and moments [N m]); M = 4, or the most actuators of any vehicle (zeros after a
        vehicle's own).
    Physics rate (index n, time ``t_phys[n]`` [s], the state *after* step n):
        qpos (N, nq) for replay; ctrl [N] (N, nu) rotor thrusts applied in step n;
        saturated (N, V) whether the mixer saturated in step n.
    Events: contacts, a list of (t [s], vehicle index, other geom name) for each new contact.
    Plans: plan (K, V, H, 3) [m] the positions the vehicle's controller predicted at tick k
        (:meth:`~mjquad.control.base.Controller.plan`: plan[k, v, i] for t[k] + (i + 1)·control_dt_s),
        NaN after its own length and at ticks without a plan (a command given to
        :meth:`Simulation.step`); H is the longest plan any controller declares; None when no
        controller of the flight has a plan.
    """

    vehicle_names: tuple[str, ...]
    physics_dt_s: float
    control_dt_s: float
    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    euler: np.ndarray
    euler_rates: np.ndarray
    ref: np.ndarray
    command: np.ndarray
    thrust: np.ndarray
    t_phys: np.ndarray
    qpos: np.ndarray
    ctrl: np.ndarray
    saturated: np.ndarray
    contacts: list = dataclasses.field(default_factory=list)
    exit_status: ExitStatus = ExitStatus.COMPLETED
    message: str = ""
    qpos_initial: np.ndarray | None = None
    wind_mps: np.ndarray | None = None  # (K, 3) air velocity at each tick [m/s], when wind is on
    sensor_noise: np.ndarray | None = None  # (K, V, 12) noise added to the measured state, when on
    plan: np.ndarray | None = None  # (K, V, H, 3) predicted positions [m] of each tick's plan, NaN-padded
    #: (K, V) physics steps after which each tick's commands reached the rotors, with a [timing]
    #: control latency (mjquad.scenario.timing); None without one
    control_delay_steps: np.ndarray | None = None

    #: arrays always present, and optional arrays (saved as empty when None)
    _ARRAYS = ("t", "pos", "vel", "euler", "euler_rates", "ref", "command", "thrust", "t_phys", "qpos", "ctrl", "saturated")
    _OPTIONAL = ("qpos_initial", "wind_mps", "sensor_noise", "plan", "control_delay_steps")

    def save(self, path) -> None:
        """Write the log as ``.npz`` (deterministic content: no wall-clock data), atomically:
        a full disk or an interrupt leaves the previous file (or none), never half of one, and
        the OSError names ``path``.
        """
        c = np.array([(t, v, g) for t, v, g in self.contacts], dtype=[("t", "f8"), ("vehicle", "i4"), ("other", "U64")])
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update({k: (getattr(self, k) if getattr(self, k) is not None else np.zeros(0)) for k in self._OPTIONAL})
        with atomic_path(Path(path)) as tmp, open(tmp, "wb") as f:
            np.savez(
                f,
                vehicle_names=np.array(self.vehicle_names),
                physics_dt_s=self.physics_dt_s,
                control_dt_s=self.control_dt_s,
                contacts=c,
                exit_status=self.exit_status.label,
                message=self.message,
                **arrays,
            )

    @classmethod
    def load(cls, path) -> "Log":
        """Read a log written by :meth:`save`. A missing file raises FileNotFoundError; a
        truncated, empty or otherwise unreadable one a one-line :class:`ConfigError` naming it.
        """
        path = Path(path)
        st = path.stat()  # raises FileNotFoundError; a FIFO or /dev/zero is never opened
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(str(path), "not a regular file; expected a log written by mjquad run")
        try:
            with np.load(path, allow_pickle=False) as z:
                status = {s.label: s for s in ExitStatus}[str(z["exit_status"])]
                return cls(
                    vehicle_names=tuple(str(n) for n in z["vehicle_names"]),
                    physics_dt_s=float(z["physics_dt_s"]),
                    control_dt_s=float(z["control_dt_s"]),
                    contacts=[(float(r["t"]), int(r["vehicle"]), str(r["other"])) for r in z["contacts"]],
                    exit_status=status,
                    message=str(z["message"]),
                    **{k: z[k] for k in cls._ARRAYS},
                    **{k: (z[k] if k in z.files and z[k].size else None) for k in cls._OPTIONAL},
                )
        except FileNotFoundError:
            raise
        except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as e:
            size = path.stat().st_size if path.exists() else 0
            raise ConfigError(str(path), f"unreadable log ({size} bytes; truncated or corrupt: {one_line(str(e)) or type(e).__name__})") from None


def check_log_shapes(log: Log, world: World, vehicle_names: Sequence[str], *, where: str) -> None:
    """A one-line :class:`ConfigError` naming ``where`` (the log's file) unless every array of
    ``log`` has the shape the compiled model of its run gives it (:class:`Log`): N rows at the
    physics rate, ``qpos`` of ``nq`` and ``ctrl`` of ``nu`` columns, K rows at the control rate
    with V vehicles, the vehicles those of the run. A log of another scene (or one edited) is
    refused before it is replayed, instead of failing inside the renderer.
    """
    m = world.model
    V = len(vehicle_names)
    if tuple(log.vehicle_names) != tuple(vehicle_names):
        raise ConfigError(where, f"the log's vehicles {list(log.vehicle_names)} are not the run's {list(vehicle_names)}")
    N, K = len(log.t_phys) if log.t_phys.ndim else -1, len(log.t) if log.t.ndim else -1
    M = max([4, *(len(h.ctrl_adr) for h in world.handles)])
    expected = {
        "t_phys": ((N,), "one time per physics step"),
        "qpos": ((N, m.nq), f"one row per physics step (t_phys), nq = {m.nq} columns of the run's model"),
        "ctrl": ((N, m.nu), f"one row per physics step (t_phys), nu = {m.nu} columns of the run's model"),
        "saturated": ((N, V), f"one row per physics step (t_phys), one column per vehicle ({V})"),
        "t": ((K,), "one time per control tick"),
        **{k: ((K, V, 3), f"one row per control tick (t), {V} vehicle(s), 3 components")
           for k in ("pos", "vel", "euler", "euler_rates", "ref")},
        "command": ((K, V, 4), f"one row per control tick (t), {V} vehicle(s), 4 components"),
        "thrust": ((K, V, M), f"one row per control tick (t), {V} vehicle(s), {M} actuators"),
        "qpos_initial": ((m.nq,), f"nq = {m.nq} numbers of the run's model"),
        "wind_mps": ((K, 3), "one row per control tick (t), 3 components"),
        "sensor_noise": ((K, V, 12), f"one row per control tick (t), {V} vehicle(s), 12 components"),
        "control_delay_steps": ((K, V), f"one row per control tick (t), one column per vehicle ({V})"),
    }
    if log.t_phys.ndim != 1 or log.t.ndim != 1:
        bad = "t_phys" if log.t_phys.ndim != 1 else "t"
        raise ConfigError(where, f"{bad} has shape {getattr(log, bad).shape}, expected one dimension (times [s])")
    for name, (shape, what) in expected.items():
        a = getattr(log, name)
        if a is None:
            continue
        if a.shape != shape:
            raise ConfigError(where, f"{name} has shape {a.shape}, expected {shape} ({what}); not the log of this run")
        if not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
            raise ConfigError(where, f"{name} holds {a.dtype} values, expected numbers")
    if log.plan is not None and (log.plan.ndim != 4 or log.plan.shape[:2] != (K, V) or log.plan.shape[3] != 3):
        raise ConfigError(where, f"plan has shape {log.plan.shape}, expected ({K}, {V}, H, 3) (positions of each tick's plan)")


def log_size_bytes(s, world: World, controllers: Sequence[Controller | None]) -> int:
    """Bytes of the arrays of the :class:`Log` of scenario ``s`` flown by ``controllers``:
    :func:`mjquad.scenario.limits.log_size_bytes` plus the plans, 3 floats per predicted position per
    vehicle per tick (:meth:`~mjquad.control.base.Controller.plan_steps`).
    """
    d = s.disturbances
    base = arrays_bytes(s.duration_s, s.physics_dt_s, s.control_dt_s, n_vehicles=len(s.vehicles), wind=d.wind_on, noise=d.noise_on)
    h = _plan_steps(world, controllers, s.control_dt_s)
    return base + round(s.duration_s / s.control_dt_s) * len(s.vehicles) * h * 3 * 8


def check_log_size(s, world: World, controllers: Sequence[Controller | None]) -> None:
    """A one-line :class:`ConfigError` naming ``duration_s`` when the log of ``s`` with these
    controllers' plans would exceed :data:`mjquad.scenario.limits.MAX_LOG_BYTES` (the longest duration
    that fits in the message).
    """
    est = log_size_bytes(s, world, controllers)
    if est <= MAX_LOG_BYTES:
        return
    per_s = est / s.duration_s
    raise ConfigError("duration_s", f"the log of {s.duration_s:g} s with the controllers' plans would take about "
                                    f"{est / (1 << 20):.0f} MiB, more than MAX_LOG_BYTES = {MAX_LOG_BYTES / (1 << 20):.0f} MiB; "
                                    f"expected duration_s <= {math.floor(MAX_LOG_BYTES / per_s)} s")


def _plan_steps(world: World, controllers: Sequence[Controller | None], control_dt_s: float) -> int:
    """H: the most predicted positions any controller's plan holds (0: none has a plan)."""
    h = 0
    for c, p in zip(controllers, world.vehicles):
        if c is not None:
            h = max(h, int(c.plan_steps(ControllerContext(p, control_dt_s, float(world.model.opt.timestep), world.obstacles))))
    return h
