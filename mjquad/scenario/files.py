"""Scenario files: TOML in (every key checked, unknown keys rejected) and out (a run's
``scenario.toml``, which rebuilds the identical model).
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

from mjquad.errors import ConfigError
from mjquad.files import read_input_bytes
from mjquad.scenario.disturbances import disturbances_from_dict
from mjquad.scenario.geometry import SHAPES
from mjquad.scenario.limits import MAX_SCENARIO_FILE_BYTES, TRAJECTORY_KEYS
from mjquad.scenario.schema import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_DT_S,
    DEFAULT_REACH_TOLERANCE_M,
    BoxObstacle,
    Formation,
    Gate,
    Obstacle,
    Scenario,
    TrajectorySpec,
    VehicleSpec,
)
from mjquad.scenario.specs import parse_spec
from mjquad.scenario.timing import timing_from_dict
from mjquad.scenario.validate import _point, check_scenario_name
from mjquad.scenario.vehicles import is_builtin

__all__ = [
    "trajectory_from_dict",
    "obstacle_from_dict",
    "scenario_from_dict",
    "load_scenario_file",
    "read_scenario_bytes",
    "with_vehicle_paths",
    "to_toml",
]

# ----------------------------------------------------------------------------- TOML loading

_TOP_KEYS = {"name", "duration_s", "physics_dt_s", "control_dt_s", "reach_tolerance_m", "vehicles", "obstacles", "formation", "disturbances",
             "timing", "thesis_figures", "parameters", "gates"}


_VEHICLE_KEYS = {"name", "start", "waypoints", "dwell_s", "controller", "vehicle", "trajectory"}


_OBSTACLE_KEYS = {"center", "radius", "height", "shape"}


_BOX_KEYS = {"shape", "center", "half_size", "yaw_deg"}


_GATE_KEYS = {"center", "yaw_deg", "width", "height"}


_FORMATION_KEYS = {"leader", "followers", "spacing_m", "targets"}


def _check_keys(field: str, d: Any, allowed: set[str], required: set[str]) -> None:
    if not isinstance(d, Mapping):
        raise ConfigError(field or "scenario", f"expected a table, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            raise ConfigError(f"{field}.{k}" if field else k, f"unknown key (expected one of {sorted(allowed)})")
    for k in sorted(required):
        if k not in d:
            raise ConfigError(f"{field}.{k}" if field else k, "missing required key")


def _number(field: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ConfigError(field, f"expected a number, got {x!r}")
    return float(x)


def _string(field: str, x: Any) -> str:
    if not isinstance(x, str):
        raise ConfigError(field, f"expected a string, got {x!r}")
    return x


def _controller_fields(field: str, x: Any) -> dict[str, Any]:
    """``controller`` and ``controller_params`` of a [[vehicles]] entry's ``controller``: a name,
    a spec string ``"mpc[horizon_s=1.5]"`` or a table ``{ name = "mpc", horizon_s = 1.5 }``.
    """
    if isinstance(x, Mapping):
        if "name" not in x:
            raise ConfigError(f"{field}.name", "missing required key (the controller's name)")
        name, over = parse_spec(_string(f"{field}.name", x["name"]), field)
        extra = {k: v for k, v in x.items() if k != "name"}
        for k in extra:
            if k in over:
                raise ConfigError(f"{field}.{k}", "given twice (in the name's spec and in the table)")
        over.update(extra)
    elif isinstance(x, str):
        name, over = parse_spec(x, field)
    else:
        raise ConfigError(field, f"expected a controller name, a spec such as \"mpc[horizon_s=1.5]\" or a table "
                                 f"{{ name = \"mpc\", horizon_s = 1.5 }}, got {x!r}")
    return {"controller": name, "controller_params": tuple((k, _frozen(v)) for k, v in over.items())}


def _frozen(v: Any) -> Any:
    return tuple(_frozen(x) for x in v) if isinstance(v, list) else v


def trajectory_from_dict(field: str, d: Any) -> TrajectorySpec:
    """A :class:`TrajectorySpec` from a ``trajectory`` inline table: ``kind`` first, then only
    that kind's keys (:data:`TRAJECTORY_KEYS`), each of the right type; the values' ranges
    are checked by :func:`check_trajectory` (through :func:`validate`).
    """
    if not isinstance(d, Mapping):
        raise ConfigError(field, f"expected an inline table {{ kind = \"circle\", ... }}, got {d!r}")
    if "kind" not in d:
        raise ConfigError(f"{field}.kind", f"missing required key (one of {sorted(TRAJECTORY_KEYS)})")
    kind = _string(f"{field}.kind", d["kind"])
    if kind not in TRAJECTORY_KEYS:
        raise ConfigError(f"{field}.kind", f"expected one of {sorted(TRAJECTORY_KEYS)}, got {kind!r}")
    req, opt = TRAJECTORY_KEYS[kind]
    _check_keys(field, d, set(req | opt | {"kind"}), set(req))
    kw: dict[str, Any] = {}
    for k, x in d.items():
        fk = f"{field}.{k}"
        if k == "kind":
            continue
        if k in ("direction", "file"):
            kw[k] = _string(fk, x)
        elif k == "center_m":
            kw[k] = _point(fk, x, 2)
        elif k == "segment_times_s":
            if not isinstance(x, list):
                raise ConfigError(fk, f"expected a list of durations [s], got {x!r}")
            kw[k] = tuple(_number(f"{fk}[{j}]", t) for j, t in enumerate(x))
        else:
            kw[k] = _number(fk, x)
    return TrajectorySpec(kind=kind, **kw)


def obstacle_from_dict(field: str, d: Any) -> Obstacle | BoxObstacle:
    """An ``[[obstacles]]`` entry: a vertical cylinder (``center`` (x, y), ``radius``, optional
    ``height``; ``shape = "cylinder"`` optional) or a box (``shape = "box"``, ``center`` (x, y, z),
    ``half_size``, optional ``yaw_deg``), each key of the right type; the values' ranges are
    checked by :func:`~mjquad.scenario.validate.validate`.
    """
    if not isinstance(d, Mapping):
        raise ConfigError(field, f"expected a table, got {type(d).__name__}")
    shape = d.get("shape", "cylinder")
    if shape not in SHAPES:
        raise ConfigError(f"{field}.shape", f"expected one of {', '.join(repr(x) for x in SHAPES)}, got {shape!r}")
    if shape == "box":
        _check_keys(field, d, _BOX_KEYS, {"center", "half_size"})
        return BoxObstacle(center=_point(f"{field}.center", d["center"], 3),  # type: ignore[arg-type]
                           half_size=_point(f"{field}.half_size", d["half_size"], 3),  # type: ignore[arg-type]
                           yaw_deg=_number(f"{field}.yaw_deg", d.get("yaw_deg", 0.0)))
    _check_keys(field, d, _OBSTACLE_KEYS, {"center", "radius"})
    return Obstacle(
        center=_point(f"{field}.center", d["center"], 2),  # type: ignore[arg-type]
        radius=_number(f"{field}.radius", d["radius"]),
        height=_number(f"{field}.height", d.get("height", 2.0)),
    )


def scenario_from_dict(d: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from the TOML layout, rejecting unknown keys and bad types."""
    _check_keys("", d, _TOP_KEYS, {"duration_s", "vehicles"})
    vehicles = []
    raw_v = d["vehicles"]
    if not isinstance(raw_v, list):
        raise ConfigError("vehicles", "expected an array of tables [[vehicles]]")
    for i, rv in enumerate(raw_v):
        f = f"vehicles[{i}]"
        _check_keys(f, rv, _VEHICLE_KEYS, {"name", "start"})
        wps = rv.get("waypoints", [])
        if not isinstance(wps, list):
            raise ConfigError(f"{f}.waypoints", f"expected a list of [x, y, z] points [m], got {wps!r}")
        traj = trajectory_from_dict(f"{f}.trajectory", rv["trajectory"]) if "trajectory" in rv else None
        if traj is not None and "dwell_s" in rv:
            raise ConfigError(f"{f}.dwell_s",
                              f"not used with a trajectory (kind {traj.kind!r}): each is timed by its own parameters")
        vehicles.append(
            VehicleSpec(
                trajectory=traj,
                name=_string(f"{f}.name", rv["name"]),
                start=_point(f"{f}.start", rv["start"], 3),  # type: ignore[arg-type]
                waypoints=tuple(_point(f"{f}.waypoints[{j}]", w, 3) for j, w in enumerate(wps)),  # type: ignore[misc]
                dwell_s=_number(f"{f}.dwell_s", rv.get("dwell_s", 10.0)),
                vehicle=_string(f"{f}.vehicle", rv["vehicle"]) if "vehicle" in rv else "ardrone",
                **_controller_fields(f"{f}.controller", rv["controller"]) if "controller" in rv else {},
            )
        )
    obstacles = []
    raw_o = d.get("obstacles", [])
    if not isinstance(raw_o, list):
        raise ConfigError("obstacles", "expected an array of tables [[obstacles]]")
    for i, ro in enumerate(raw_o):
        obstacles.append(obstacle_from_dict(f"obstacles[{i}]", ro))
    raw_g = d.get("gates", [])
    if not isinstance(raw_g, list):
        raise ConfigError("gates", "expected an array of tables [[gates]]")
    gates = []
    for i, rg in enumerate(raw_g):
        f = f"gates[{i}]"
        _check_keys(f, rg, _GATE_KEYS, _GATE_KEYS)
        gates.append(Gate(center=_point(f"{f}.center", rg["center"], 3), yaw_deg=_number(f"{f}.yaw_deg", rg["yaw_deg"]),  # type: ignore[arg-type]
                          width=_number(f"{f}.width", rg["width"]), height=_number(f"{f}.height", rg["height"])))
    formation = None
    if "formation" in d:
        rf = d["formation"]
        _check_keys("formation", rf, _FORMATION_KEYS, {"leader", "followers"})
        fol = rf["followers"]
        if not isinstance(fol, list):
            raise ConfigError("formation.followers", f"expected a list of vehicle names, got {fol!r}")
        targets = rf.get("targets", {})
        if not isinstance(targets, Mapping):
            raise ConfigError("formation.targets", f"expected a table follower = \"vehicle\", got {targets!r}")
        formation = Formation(
            leader=_string("formation.leader", rf["leader"]),
            followers=tuple(_string(f"formation.followers[{j}]", x) for j, x in enumerate(fol)),
            spacing_m=_number("formation.spacing_m", rf.get("spacing_m", 1.3)),
            targets=tuple((str(k), _string(f"formation.targets.{k}", t)) for k, t in targets.items()),
        )
    if "name" not in d:
        check_scenario_name(default_name, hint=" (taken from the scenario file's name; set name = \"...\" in the file)")
    return Scenario(
        name=_string("name", d.get("name", default_name)),
        duration_s=_number("duration_s", d["duration_s"]),
        vehicles=tuple(vehicles),
        obstacles=tuple(obstacles),
        gates=tuple(gates),
        formation=formation,
        physics_dt_s=_number("physics_dt_s", d.get("physics_dt_s", DEFAULT_PHYSICS_DT_S)),
        control_dt_s=_number("control_dt_s", d.get("control_dt_s", DEFAULT_CONTROL_DT_S)),
        reach_tolerance_m=_number("reach_tolerance_m", d.get("reach_tolerance_m", DEFAULT_REACH_TOLERANCE_M)),
        disturbances=disturbances_from_dict(d.get("disturbances", {})),
        timing=timing_from_dict(d.get("timing", {})),
        thesis_figures=_thesis_figures(d.get("thesis_figures", {})),
        parameters=_parameters(d.get("parameters", {})),
    )


def _parameters(d: Any) -> tuple[tuple[str, float], ...]:
    """``[parameters]``: the values a parameterised built-in was made with (a record)."""
    if not isinstance(d, Mapping):
        raise ConfigError("parameters", f"expected a table name = number, e.g. {{ speed_mps = 3.0 }}, got {d!r}")
    return tuple((str(k), _number(f"parameters.{k}", v)) for k, v in d.items())


def _thesis_figures(d: Any) -> tuple[tuple[str, int], ...]:
    if not isinstance(d, Mapping):
        raise ConfigError("thesis_figures", f"expected a table controller = number, e.g. {{ pd = 1, \"*\" = 5 }}, got {d!r}")
    return tuple((str(k), v) for k, v in d.items())


def load_scenario_file(path: str | Path) -> Scenario:
    """Read a TOML scenario file; every problem is a one-line :class:`ConfigError`. The file
    must be a regular file of at most :data:`~mjquad.scenario.limits.MAX_SCENARIO_FILE_BYTES`,
    checked before it is opened (:func:`mjquad.files.read_input_bytes`).
    """
    p = Path(path)
    try:
        text = read_scenario_bytes(p, str(p)).decode("utf-8")
    except OSError as e:
        raise ConfigError(str(p), f"cannot read scenario file: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise ConfigError(str(p), "expected a UTF-8 TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(str(p), f"malformed TOML: {e}") from None
    return with_vehicle_paths(scenario_from_dict(data, default_name=p.stem), p.parent)


def read_scenario_bytes(path: Path, field: str) -> bytes:
    """A scenario file's bytes, after :func:`mjquad.files.input_file_size` checked it (a regular
    file of at most :data:`~mjquad.scenario.limits.MAX_SCENARIO_FILE_BYTES`) before it is opened.
    """
    return read_input_bytes(Path(path), field, what="a TOML scenario file", max_bytes=MAX_SCENARIO_FILE_BYTES,
                            limit="MAX_SCENARIO_FILE_BYTES")


def with_vehicle_paths(s: Scenario, base_dir: Path) -> Scenario:
    """``s`` with each vehicle file and each trajectory's CSV file given by a relative path made
    absolute against ``base_dir`` (the scenario file's directory); built-in vehicle names are kept.
    """
    out = []
    for v in s.vehicles:
        if not is_builtin(v.vehicle) and not Path(v.vehicle).is_absolute():
            v = dataclasses.replace(v, vehicle=str((Path(base_dir) / v.vehicle).resolve()))
        tr = v.trajectory
        if tr is not None and tr.kind == "csv" and tr.file and not Path(tr.file).is_absolute():
            csv = str((Path(base_dir) / tr.file).resolve())
            v = dataclasses.replace(v, trajectory=dataclasses.replace(tr, file=csv))
        out.append(v)
    return dataclasses.replace(s, vehicles=tuple(out))


def _comment_line(text: str) -> str:
    """One TOML comment line: control characters (a newline or tab in a file name, say) are
    written as escapes, since TOML comments may not hold them.
    """
    return "# " + "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


#: An array of numbers as ``tomli_w`` writes it, one element per line (its strings are always
#: quoted and escaped, so a line holding a bare number followed by a comma is an array element).
_NUMBER_ARRAY = re.compile(r"\[\n((?:[ ]*[-+0-9.eEinfa]+,\n)+)[ ]*\]")


def _inline_number_arrays(text: str) -> str:
    """Points on one line (``[0.0, 0.0, 1.0]``); a list of points keeps one point per line."""
    return _NUMBER_ARRAY.sub(lambda m: "[" + ", ".join(x.strip().rstrip(",") for x in m.group(1).splitlines()) + "]", text)


def to_toml(d: Mapping[str, Any], comments: Sequence[str] = ()) -> str:
    """The TOML text of a :meth:`Scenario.to_dict` layout (written by ``tomli_w``, which
    escapes every string; points on one line each), after ``comments``, each a ``#`` line;
    ``tomllib.loads`` gives ``d`` back.
    """
    import tomli_w

    return "".join(_comment_line(c) + "\n" for c in comments) + _inline_number_arrays(tomli_w.dumps(d))
