"""The bounds a scenario is checked against, each with its unit and its argument, and the size of
the log a scenario asks for (the log is kept whole in memory).
"""

from __future__ import annotations

import math
import re

from mjquad.errors import ConfigError

__all__ = [
    "THESIS_FIGURE_NUMBERS",
    "RATE_RATIO_TOLERANCE",
    "ARENA_HALF_EXTENT_M",
    "MAX_ALTITUDE_M",
    "ARENA_LIMIT_M",
    "MIN_PHYSICS_DT_S",
    "MAX_PHYSICS_DT_S",
    "MAX_CONTROL_DT_S",
    "MAX_LOG_BYTES",
    "MAX_SCENARIO_FILE_BYTES",
    "MAX_MJCF_FILE_BYTES",
    "MAX_VEHICLE_FILES_BYTES",
    "MAX_TRAJECTORY_ROWS",
    "MAX_TRAJECTORY_FILE_BYTES",
    "FORMATION_MARGIN_M",
    "MAX_NAME_LENGTH",
    "SCENARIO_NAME_RE",
    "TRAJECTORY_KEYS",
    "control_substeps",
    "log_size_bytes",
]

#: The numbers N of the thesis' chapter-8 figures (Fig. 8.N) that flights can reproduce.
THESIS_FIGURE_NUMBERS = range(1, 24)


#: Relative tolerance on control_dt / physics_dt being a whole number (dm_control uses 1e-8).
RATE_RATIO_TOLERANCE = 1e-8


#: Horizontal half-extent of the arena [m]: the floor in assets/arena.xml is 10 m x 10 m half-size.
ARENA_HALF_EXTENT_M = 10.0


#: Highest altitude [m] a start or waypoint may have (the arena's limit is above it, see sim.py).
MAX_ALTITUDE_M = 6.0


#: Largest |x|, |y| [m] of a start, a waypoint or a formation follower's virtual point: one metre
#: inside the arena's edge, where leaving it counts as divergence (sim.ArenaLimits).
ARENA_LIMIT_M = ARENA_HALF_EXTENT_M - 1.0


# ----------------------------------------------------------------------------- limits
#
# Rates. The physics step must resolve the fastest dynamics of the vehicle and of MuJoCo's
# contacts, and not be so small that a flight takes absurdly long:
#
# - largest, 10 ms: MuJoCo's contacts are soft constraints whose reference response has the
#   default time constant solref[0] = 0.02 s (assets/ sets none), and MuJoCo requires that time
#   constant to be at least twice the timestep for stable contacts; 10 ms also leaves 3 explicit
#   Euler steps per time constant of the 0.03 s rotor lag of [disturbances] and ~80 per period of
#   the PD attitude loop (k_p = 64 1/s^2, omega_n = 8 rad/s);
# - smallest, 0.1 ms: already 300 steps per rotor-lag time constant, nothing faster is modelled;
#   one vehicle with the PD then simulates at ~30x real time (measured: ~370x at the default
#   2 ms), and every step costs 97 bytes of log for one vehicle (1 GiB per ~18 min of flight). A
#   smaller step only makes the run slower (1e-7 s: 20 000 times the default's steps).
#
# The control period is at least one physics step (a whole multiple of it) and at most 0.1 s
# (10 Hz, the low end of real quadrotor position loops): a command is held for a whole period,
# and an attitude loop closed at the control rate with the PD's omega_n = 8 rad/s has
# omega_n * T = 0.8 rad there, ~8 samples per natural period; measured on `square`, the MPC
# controllers reach 4 of 5 waypoints at 0.1 s and 1 of 5 at 0.2 s (the flight then tests the
# sample-and-hold, not the controller).

#: Smallest physics step [s] (10 kHz).
MIN_PHYSICS_DT_S = 1e-4


#: Largest physics step [s] (100 Hz): half MuJoCo's default contact time constant (0.02 s).
MAX_PHYSICS_DT_S = 1e-2


#: Largest control period [s] (10 Hz).
MAX_CONTROL_DT_S = 0.1


# Log memory. The whole Log (mjquad.simulation.log.Log) is held in memory during the flight, written
# uncompressed to log.npz (the same size) and replayed whole for the video. While the loop runs,
# working arrays at the control rate come on top (the 19-column state buffer, per-tick compute
# times, the disturbance realisation), and the metrics make temporaries at the physics rate:
# measured on a one-vehicle `square` of 4000 s (222 MiB of log), the run's memory grew by 1.2
# times the log while flying and 1.8 times it at its peak (metrics). 1 GiB of log is therefore
# about 2 GiB of memory for one run, safe on an ordinary 8 GiB machine, while allowing ~5.1 h
# of one vehicle at 500 Hz physics / 50 Hz control (1.8 h for three vehicles), 370 times the
# thesis' longest flight (50 s). `mjquad compare` flies one run per worker at once: its peak is up to
# workers times that. duration_s needs no bound of its own: through this one it is at most
# ~26 h (one vehicle at the widest rates, 100 Hz physics and 10 Hz control).

#: Largest log a scenario may produce [bytes] (1 GiB), estimated by :func:`log_size_bytes`.
MAX_LOG_BYTES = 1 << 30


# Input files. Each file a run reads is checked before it is opened (os.stat): it must be a
# regular file (a directory, a FIFO or /dev/zero is refused, never read until the memory runs
# out) no larger than its limit, and everything read is copied into the run directory (the
# scenario as scenario.toml, the vehicle's files, the trajectory's CSV), once per run of a
# campaign.
#
# - A scenario file: the built-in scenarios are 0.3-0.6 kB as TOML; a waypoint is one line of about
#   20 bytes ("[-2.0, -2.0, 1.0],"), so 1 MiB is ~50 000 waypoints, far more than anything flown
#   (the longest built-in has 5); tomllib parses 1 MiB (55 000 waypoints) in 0.6 s (measured).
# - A vehicle's MJCF file and each file it includes: the built-in vehicles are 5-9 kB; 1 MiB of
#   MJCF is ~25 000 elements, a thousand times a quadrotor's; dm_control's parser, which reads
#   it into Python objects, took 4.4 s and 230 MB for 1 MiB (measured: 12 800 bodies with a
#   geom each), before MuJoCo compiles it.
# - Everything a vehicle uses (its MJCF files, meshes, skins, height fields, textures): 32 MiB
#   holds a detailed mesh (a binary STL of 200 000 triangles is 10 MB) and a 2048 x 2048 texture
#   (16 MiB as raw RGBA, less as PNG); each run copies them (a campaign of 45 runs: up to 1.4 GiB
#   of copies).
# - A CSV trajectory: an hour at 1 kHz is 3.6 M samples; 4 M rows keeps that with 10 % to
#   spare, and is read into 8 bytes per number (160 MB for 5 columns; the spline through them
#   holds a few times that). A row is at most ~125 bytes as numpy's savetxt writes it by default
#   ("%.18e", 25 characters a number, 5 columns), so 512 MiB holds that hour in that format;
#   the file is read line by line, never whole, and copied into each run. Measured: that hour
#   (3.6 M rows, 454 MB) is read and its spline made in 27 s with 0.8 GB more memory (before,
#   when the file was read whole and parsed into lists, 5.4 M rows took 91 s and 3.5 GB).

#: Largest scenario (TOML) file [bytes] (1 MiB).
MAX_SCENARIO_FILE_BYTES = 1 << 20


#: Largest vehicle MJCF file, and each file it includes [bytes] (1 MiB).
MAX_MJCF_FILE_BYTES = 1 << 20


#: Largest total [bytes] of a vehicle's files: its MJCF, includes, meshes, textures (32 MiB).
MAX_VEHICLE_FILES_BYTES = 32 << 20


#: Most samples (rows) of a CSV trajectory file (an hour at 1 kHz is 3.6 M).
MAX_TRAJECTORY_ROWS = 4_000_000


#: Largest CSV trajectory file [bytes] (512 MiB: 4 M rows of ~125 bytes, numpy's savetxt format).
MAX_TRAJECTORY_FILE_BYTES = 512 << 20


# Formation. Two vehicles' formation slots must be at least two hull radii apart plus a margin
# for tracking error. In the thesis' formation flight the MPC controllers' followers stay within
# 0.15 m of their virtual points, the PD's within 0.35 m; measured, with the followers starting on
# their slots, the MPCs are collision-free from l_d = 0.60 m and the PD from l_d = 0.80 m (8
# collisions at 0.72 m). A 0.3 m margin (l_d >= 2 * 0.26 + 0.3 = 0.82 m for the thesis' hull) is
# twice the MPCs' largest error and clears the PD's measured collisions.

#: Free space [m] required between two vehicles' hulls when both sit on their formation slots.
FORMATION_MARGIN_M = 0.3


# Names. The scenario name becomes part of a run directory's name (runs/<name>-<controller>-<time>,
# campaigns/<campaign>/<name>/...), a vehicle's name the prefix of its MJCF elements and a key of
# metrics.json: both must be plain, portable file-name components.

#: Longest scenario or vehicle name [characters].
MAX_NAME_LENGTH = 64


#: A scenario name: letters, digits, '_', '-', '.'; first a letter or digit (so never '.', '..' or
#: a hidden file), never last a '.' (Windows drops it).
SCENARIO_NAME_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9_.-]*[A-Za-z0-9_-])?$")


_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")


#: Device names Windows reserves whatever the extension (CON, nul.txt...): not portable.
_RESERVED_NAMES = frozenset({"CON", "PRN", "AUX", "NUL"} | {f"{p}{i}" for p in ("COM", "LPT") for i in range(1, 10)})


#: Trajectory kinds of a ``[[vehicles]]`` entry's ``trajectory`` table → (required keys, optional keys).
TRAJECTORY_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "min-snap": (frozenset(), frozenset({"speed_mps", "segment_times_s"})),
    "circle": (frozenset({"center_m", "radius_m", "speed_mps", "altitude_m"}),
               frozenset({"direction", "phase_deg", "ramp_s"})),
    "lemniscate": (frozenset({"center_m", "size_m", "period_s", "altitude_m"}), frozenset({"ramp_s"})),
    "csv": (frozenset({"file"}), frozenset()),
}


def control_substeps(control_dt_s: float, physics_dt_s: float) -> int:
    """Number of physics steps per control period; ConfigError unless it is a whole number."""
    if not (physics_dt_s > 0 and math.isfinite(physics_dt_s)):
        raise ConfigError("physics_dt_s", f"expected a positive number of seconds, got {physics_dt_s!r}")
    if not (control_dt_s > 0 and math.isfinite(control_dt_s)):
        raise ConfigError("control_dt_s", f"expected a positive number of seconds, got {control_dt_s!r}")
    ratio = control_dt_s / physics_dt_s
    n = round(ratio)
    if n < 1 or abs(ratio - n) > RATE_RATIO_TOLERANCE * max(1.0, ratio):
        raise ConfigError(
            "control_dt_s",
            f"expected a whole multiple of physics_dt_s = {physics_dt_s} s, got {control_dt_s} s "
            f"(ratio {ratio:.6g})",
        )
    return n


def log_size_bytes(duration_s: float, physics_dt_s: float, control_dt_s: float, *, n_vehicles: int,
                   wind: bool = False, noise: bool = False) -> int:
    """Bytes of the arrays of the :class:`mjquad.simulation.log.Log` a completed flight produces.

    The loop runs K = round(duration_s / control_dt_s) control ticks of S = control_dt_s /
    physics_dt_s physics steps (N = K S), as :class:`mjquad.simulation.simulator.Simulator` does. With V vehicles
    (each a free body, nq = 7 V, and 4 rotors, nu = 4 V) and 8-byte floats:

    - per tick: ``t`` 1 + ``pos``, ``vel``, ``euler``, ``euler_rates``, ``ref`` 3 V each +
      ``command``, ``thrust`` 4 V each = 8 (1 + 23 V) bytes; with wind on, ``wind_mps`` 3 floats
      more; with sensor noise on, ``sensor_noise`` 12 V floats more;
    - per physics step: ``t_phys`` 1 + ``qpos`` 7 V + ``ctrl`` 4 V floats and ``saturated`` V
      booleans = 8 (1 + 11 V) + V bytes;
    - once: ``qpos_initial``, 7 V floats.

    Events (the contacts list) and scalars are not counted. A flight that stops early has less.
    """
    V = int(n_vehicles)
    K = round(duration_s / control_dt_s)
    S = control_substeps(control_dt_s, physics_dt_s)
    per_tick = 8 * (1 + 23 * V) + (8 * 3 if wind else 0) + (8 * 12 * V if noise else 0)
    per_step = 8 * (1 + 11 * V) + V
    return 8 * 7 * V + K * (per_tick + S * per_step)

