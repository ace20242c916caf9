"""The delays a real computer adds, as scenario data (docs/models.md#delays). Off by default: the
thesis' flights have none, and with no ``[timing]`` table a flight is bit for bit what it was.

TOML (``[timing]``, every key optional)::

    control_latency_s = 0.004      # fixed: each command reaches the actuators 4 ms after its tick
    # control_latency_s = "measured"  # or: after the controller's own measured compute time
    sensor_latency_s = 0.01        # the controller sees the state of 10 ms ago

Models (the simulation, :mod:`mjquad.simulation.delays`):

- **Control latency.** What the controllers compute from the state at tick k reaches the rotors
  d physics steps later (the actuator controls of the steps between still come from the commands
  before). ``control_latency_s`` = L [s]: d = ⌈L/Δt⌉ physics steps of Δt, the same at every tick;
  deterministic. ``"measured"``: d_k = ⌈c_k/Δt⌉ with c_k the wall time the controller's
  ``compute`` took at tick k (``time.perf_counter``), per vehicle; the flight then depends on the
  machine and its load, is **not** bit-reproducible, and its metrics say so. Where a later
  command arrives before an earlier one (a fast tick after a slow one), the rotors take the
  newest that has arrived. A controller with an inner loop at the physics rate is delayed as a
  whole: its rotor controls reach the rotors d steps after it computed them.
- **Sensor latency.** The state a controller's ``compute`` sees is the true state of
  s = ⌈L_s/Δt⌉ physics steps before the tick (the hover at the start before t = 0), with the
  scenario's sensor noise on top. Inner attitude loops at the physics rate read the attitude of
  the step itself (an IMU at the physics rate, as for the sensor noise).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from mjquad.errors import ConfigError

__all__ = [
    "MEASURED",
    "MAX_LATENCY_S",
    "Timing",
    "timing_from_dict",
    "latency_steps",
]

#: The value of ``control_latency_s`` that applies each tick's measured compute time.
MEASURED = "measured"
#: Largest latency a scenario may ask for [s]: a second is no computer's delay, but a typo.
MAX_LATENCY_S = 1.0
#: Slack [-] of a physics step when a latency is rounded up to whole steps, so that a latency
#: of exactly k steps written in decimal (0.006 s at 2 ms) is k steps, not k + 1.
_ROUNDING_SLACK = 1e-9

_KEYS = ("control_latency_s", "sensor_latency_s")


def latency_steps(latency_s: float, physics_dt_s: float) -> int:
    """⌈latency/Δt⌉ physics steps (0 for no latency)."""
    if latency_s <= 0.0:
        return 0
    return max(1, math.ceil(latency_s / physics_dt_s - _ROUNDING_SLACK))


@dataclasses.dataclass(frozen=True)
class Timing:
    """A scenario's ``[timing]`` (module docstring).

    Attributes:
        control_latency_s: the fixed control latency [s] (0: none), or :data:`MEASURED`.
        sensor_latency_s: the sensor latency [s] (0: none).
    """

    control_latency_s: float | str = 0.0
    sensor_latency_s: float = 0.0

    def __post_init__(self) -> None:
        c = self.control_latency_s
        if c != MEASURED:
            _latency("timing.control_latency_s", c, measured=True)
        _latency("timing.sensor_latency_s", self.sensor_latency_s, measured=False)

    @property
    def measured(self) -> bool:
        return self.control_latency_s == MEASURED

    @property
    def any_on(self) -> bool:
        return self.measured or self.control_latency_s > 0.0 or self.sensor_latency_s > 0.0

    def to_dict(self) -> dict[str, Any]:
        """The TOML table, the keys that are on."""
        out: dict[str, Any] = {}
        if self.measured or self.control_latency_s > 0.0:
            out["control_latency_s"] = self.control_latency_s
        if self.sensor_latency_s > 0.0:
            out["sensor_latency_s"] = self.sensor_latency_s
        return out


def _latency(field: str, x: Any, *, measured: bool) -> None:
    alt = f" or \"{MEASURED}\"" if measured else ""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not 0.0 <= x <= MAX_LATENCY_S:
        raise ConfigError(field, f"expected a latency from 0 to {MAX_LATENCY_S:g} s{alt}, got {x!r}")


def timing_from_dict(d: Mapping[str, Any]) -> Timing:
    """A :class:`Timing` from the ``[timing]`` table (unknown keys are an error)."""
    if not isinstance(d, Mapping):
        raise ConfigError("timing", f"expected a table, got {d!r}")
    for k in d:
        if k not in _KEYS:
            raise ConfigError(f"timing.{k}", f"unknown key; expected one of {', '.join(_KEYS)}")
    c = d.get("control_latency_s", 0.0)
    if isinstance(c, str) and c != MEASURED:
        raise ConfigError("timing.control_latency_s", f"expected a latency in seconds or \"{MEASURED}\", got {c!r}")
    return Timing(control_latency_s=c, sensor_latency_s=d.get("sensor_latency_s", 0.0))
