"""Disturbances as scenario data, seeded: wind and gusts, sensor noise, plant/model mismatch,
rotor lag. All are off by default (the thesis' flights are in still air with an exact model).

TOML (``[disturbances]``, every key optional)::

    wind_mps = [1.0, 0.0, 0.0]        # steady wind velocity w0, world frame [m/s]
    gust_std_mps = 0.5                 # standard deviation of each gust component [m/s]
    gust_time_constant_s = 2.0         # correlation time T_g of the gusts [s]
    drag_coefficient_nspm = 0.15       # k in F = -k (v - w) [N s/m]; default m / 2.8 s per vehicle
    noise_pos_m = 0.01                 # sensor noise std on position [m]
    noise_vel_mps = 0.02               # ... on velocity [m/s]
    noise_angle_rad = 0.005            # ... on Euler angles [rad]
    noise_rate_radps = 0.02            # ... on Euler-angle rates [rad/s]
    mass_scale = 1.1                   # plant mass / the controllers' model mass [-]
    inertia_scale = 1.1                # plant inertia / the model's [-]
    rotor_time_constant_s = 0.03       # first-order rotor lag [s] (MuJoCo actuator dynamics)

Models:

- **Wind.** A spatially uniform air velocity w(t) = w0 + g(t), with each gust component g an
  Ornstein–Uhlenbeck process (first-order low-pass white noise) of standard deviation σ_g and
  correlation time T_g, sampled at the control rate. Each vehicle feels the linear drag
  F = −k·(v − w(t)) at its centre of mass, updated at every physics step (rotor drag of small
  quadrotors is close to linear in air-relative velocity; k ≈ 0.15 N s/m is the order
  identified for AR.Drone-class vehicles, 0.42 kg). From rest, a vehicle with hover thrust in
  steady wind drifts downwind with v(t) = w0·(1 − exp(−k t/m)). Unless the scenario gives k, each
  vehicle gets k = m/τ_d with the AR.Drone's drift time constant τ_d = m/k = 2.8 s
  (:data:`DEFAULT_DRAG_TIME_CONSTANT_S`): the same wind then pushes every vehicle with the same
  acceleration, instead of blowing a 27 g vehicle away with the force meant for a 420 g one.
- **Sensor noise.** Gaussian noise added to the state the controllers' ``compute`` sees
  (position, velocity, Euler angles and their rates; body rates and quaternion made
  consistent with the noisy angles). The log records the true state. Inner attitude loops at
  the physics rate read the true attitude (a 500 Hz IMU attitude estimate is far better than
  the 50 Hz state estimate this models).
- **Mismatch.** The plant's mass and inertia (in the compiled MuJoCo model) are scaled; the
  controllers keep the nominal parameters read back from the MJCF.
- **Rotor lag.** Each motor becomes a first-order filter ḟ = (f_cmd − f)/τ (MuJoCo's
  ``dyntype="filter"``), set in the MJCF before compiling.

Realisations are drawn from their own random streams of the run's seed, so a given seed gives
the same wind and noise sequences for every controller.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np

from mjquad.errors import ConfigError

__all__ = [
    "ARDRONE_DRAG_NSPM",
    "ARDRONE_MASS_KG",
    "DEFAULT_DRAG_TIME_CONSTANT_S",
    "Disturbances",
    "disturbances_from_dict",
    "Realisation",
    "realise",
    "apply_disturbance_overrides",
]

#: Linear drag coefficient identified for AR.Drone-class vehicles [N s/m], at their mass [kg].
ARDRONE_DRAG_NSPM = 0.15
ARDRONE_MASS_KG = 0.42
#: Drift time constant m/k [s] of a vehicle whose drag coefficient the scenario does not give:
#: the AR.Drone's, 0.42 kg / 0.15 N s/m = 2.8 s.
DEFAULT_DRAG_TIME_CONSTANT_S = ARDRONE_MASS_KG / ARDRONE_DRAG_NSPM


@dataclasses.dataclass(frozen=True)
class Disturbances:
    """Disturbance settings (see the module docstring); the defaults switch everything off."""

    wind_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_mps: float = 0.0
    gust_time_constant_s: float = 2.0
    drag_coefficient_nspm: float | None = None
    noise_pos_m: float = 0.0
    noise_vel_mps: float = 0.0
    noise_angle_rad: float = 0.0
    noise_rate_radps: float = 0.0
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    rotor_time_constant_s: float = 0.0

    def __post_init__(self) -> None:
        f = "disturbances"
        w = self.wind_mps
        if not (isinstance(w, (tuple, list)) and len(w) == 3 and all(isinstance(c, (int, float)) and math.isfinite(c) for c in w)):
            raise ConfigError(f"{f}.wind_mps", f"expected 3 numbers [m/s], got {w!r}")
        for name, lo, strict, unit in (
            ("gust_std_mps", 0.0, False, "m/s"),
            ("gust_time_constant_s", 0.0, True, "s"),
            ("noise_pos_m", 0.0, False, "m"),
            ("noise_vel_mps", 0.0, False, "m/s"),
            ("noise_angle_rad", 0.0, False, "rad"),
            ("noise_rate_radps", 0.0, False, "rad/s"),
            ("mass_scale", 0.0, True, "-"),
            ("inertia_scale", 0.0, True, "-"),
            ("rotor_time_constant_s", 0.0, False, "s"),
        ):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (v > lo if strict else v >= lo)
            if not ok:
                raise ConfigError(f"{f}.{name}", f"expected a {'positive' if strict else 'non-negative'} number [{unit}], got {v!r}")
        k = self.drag_coefficient_nspm
        if k is not None:
            if not (isinstance(k, (int, float)) and not isinstance(k, bool) and math.isfinite(k) and k >= 0.0):
                raise ConfigError(f"{f}.drag_coefficient_nspm", f"expected a non-negative number [N s/m], got {k!r}")
            if self.wind_on and k == 0.0:
                raise ConfigError(f"{f}.drag_coefficient_nspm", "wind needs a positive drag coefficient [N s/m] to act")

    def drag_nspm(self, mass_kg: float) -> float:
        """The drag coefficient k [N s/m] of a vehicle of ``mass_kg`` [kg]: the scenario's, or
        m / :data:`DEFAULT_DRAG_TIME_CONSTANT_S` (exactly 0.15 N s/m at the AR.Drone's 0.42 kg).
        """
        if self.drag_coefficient_nspm is not None:
            return self.drag_coefficient_nspm
        return ARDRONE_DRAG_NSPM * (mass_kg / ARDRONE_MASS_KG)

    @property
    def wind_on(self) -> bool:
        return any(c != 0.0 for c in self.wind_mps) or self.gust_std_mps > 0.0

    @property
    def noise_on(self) -> bool:
        return any(x > 0.0 for x in (self.noise_pos_m, self.noise_vel_mps, self.noise_angle_rad, self.noise_rate_radps))

    @property
    def any_on(self) -> bool:
        return self.wind_on or self.noise_on or self.mass_scale != 1.0 or self.inertia_scale != 1.0 or self.rotor_time_constant_s > 0

    def to_dict(self) -> dict[str, Any]:
        """The settings as a TOML-ready table (a drag coefficient left to the vehicle is absent)."""
        d = dataclasses.asdict(self)
        d["wind_mps"] = list(self.wind_mps)
        if d["drag_coefficient_nspm"] is None:
            del d["drag_coefficient_nspm"]
        return d


def disturbances_from_dict(d: Mapping[str, Any]) -> Disturbances:
    """From the TOML table, rejecting unknown keys and wrong types."""
    fields = {f.name for f in dataclasses.fields(Disturbances)}
    if not isinstance(d, Mapping):
        raise ConfigError("disturbances", "expected a table [disturbances]")
    kw: dict[str, Any] = {}
    for k, v in d.items():
        if k not in fields:
            raise ConfigError(f"disturbances.{k}", f"unknown key (expected one of {sorted(fields)})")
        if k == "wind_mps":
            if not isinstance(v, list) or len(v) != 3 or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v):
                raise ConfigError("disturbances.wind_mps", f"expected a list of 3 numbers [m/s], got {v!r}")
            kw[k] = tuple(float(c) for c in v)
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"disturbances.{k}", f"expected a number, got {v!r}")
            kw[k] = float(v)
    return Disturbances(**kw)


@dataclasses.dataclass
class Realisation:
    """The random sequences of one run (identical for every controller given the seed).

    Attributes:
        wind_mps: (K, 3) air velocity w(t_k) at each control tick, held over the period [m/s].
        noise: (K, V, 12) noise on (pos, vel, euler, euler_rates) of each vehicle at each tick.
    """

    wind_mps: np.ndarray
    noise: np.ndarray


def realise(dist: Disturbances, seed: int, n_ticks: int, *, n_vehicles: int, control_dt_s: float) -> Realisation:
    """Draw the wind and noise sequences from the run's seed (own streams)."""
    wind_ss, noise_ss = np.random.SeedSequence([seed, 0x5EED]).spawn(2)
    wind = np.tile(np.asarray(dist.wind_mps, dtype=float), (n_ticks, 1))
    if dist.gust_std_mps > 0.0:
        rng = np.random.default_rng(wind_ss)
        a = math.exp(-control_dt_s / dist.gust_time_constant_s)
        b = dist.gust_std_mps * math.sqrt(1.0 - a * a)  # keeps the stationary std at gust_std
        g = np.zeros(3)
        e = rng.standard_normal((n_ticks, 3))
        for k in range(n_ticks):
            g = a * g + b * e[k] if k else dist.gust_std_mps * e[0]
            wind[k] += g
    noise = np.zeros((n_ticks, n_vehicles, 12))
    if dist.noise_on:
        rng = np.random.default_rng(noise_ss)
        std = np.repeat([dist.noise_pos_m, dist.noise_vel_mps, dist.noise_angle_rad, dist.noise_rate_radps], 3)
        noise = rng.standard_normal((n_ticks, n_vehicles, 12)) * std
    return Realisation(wind, noise)


def apply_disturbance_overrides(s, items: Sequence[str]):
    """``s`` (a :class:`~mjquad.scenario.Scenario`) with ``--disturb KEY=VALUE`` items (VALUE in
    TOML syntax) over its [disturbances]; a ConfigError naming the key for a bad item.
    """
    import tomllib

    if not items:
        return s
    table = s.disturbances.to_dict()
    for item in items:
        if "=" not in item:
            raise ConfigError("--disturb", f"expected KEY=VALUE, got {item!r}")
        key, value = (x.strip() for x in item.split("=", 1))
        try:
            table[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            raise ConfigError(f"--disturb {key}", f"expected a TOML value (a number or [x, y, z]), got {value!r}") from None
    return dataclasses.replace(s, disturbances=disturbances_from_dict(table))
