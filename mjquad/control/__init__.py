"""Controller registry.

Built-in controllers register with the :func:`register` decorator. Another installed package
adds one without touching mjquad by declaring an entry point in the ``mjquad.controllers``
group, whose value is a :class:`~mjquad.control.base.Controller` subclass::

    [project.entry-points."mjquad.controllers"]
    my-ctrl = "my_package.module:MyController"

Entry points are loaded the first time the registry is consulted. An entry point that fails
to load (an import error, a ``sys.exit``, not a Controller subclass) or that reuses a name
already registered (a built-in such as ``pd``, or another package's) is skipped with a one-line
warning on stderr naming its distribution, so every other command still works; asking for a
skipped broken controller by name is a :class:`~mjquad.errors.ConfigError` with the reason
(exit 2). Registering a name twice from code is an error; an unknown name is a ConfigError
that lists the valid ones.

Parameters (:mod:`mjquad.control.params`): :func:`make` builds a controller from a name or a
spec string (``mpc[horizon_s=1.5]``) plus overrides, :func:`resolve` gives the complete values
it would fly with, :func:`expand_sweep` turns ``mpc.horizon_s=0.5,1,2`` into campaign variants.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any, Callable, Mapping, Sequence

from mjquad.control import params as _params
from mjquad.control.base import Command, Controller, ControllerContext, DangerZone
from mjquad.control.params import Variant
from mjquad.errors import ConfigError, describe, warn
from mjquad.scenario.specs import format_spec, parse_param, parse_spec, split_specs

ENTRY_POINT_GROUP = "mjquad.controllers"
#: The built-in controllers: name → ``module:Class`` (as an entry point's value). A module is
#: imported when one of its names is first asked for, so listing the names (``mjquad list``) or
#: flying ``pd`` does not import the MPCs' solvers (scipy.linalg, OSQP); tests/test_registry.py
#: checks that this table is what the modules register.
BUILTIN = {
    "pd": "mjquad.control.pd:SaturatedPD",
    "mpc": "mjquad.control.mpc:MPCController",
    "mpc-of": "mjquad.control.mpc_variants:OffsetFreeMPCController",
    "mpc-att": "mjquad.control.mpc_variants:AttitudeMPCController",
    "obstacle-mpc": "mjquad.control.obstacle_mpc:ObstacleMPCController",
    "se3": "mjquad.control.se3:GeometricSE3",
    "policy": "mjquad.control.policy:PolicyController",
    "nmpc": "mjquad.control.nmpc:NonlinearMPC",
    "mppi": "mjquad.control.mppi:MPPIController",
    "predictive-sampling": "mjquad.control.mppi:PredictiveSamplingController",
}
#: Modules of the built-in controllers.
BUILTIN_MODULES = tuple(dict.fromkeys(v.split(":")[0] for v in BUILTIN.values()))

_REGISTRY: dict[str, type[Controller]] = {}
#: Entry points that could not be loaded: name → one line saying which distribution and why.
_BROKEN: dict[str, str] = {}
_loaded = False

__all__ = ["Command", "Controller", "ControllerContext", "DangerZone", "register", "names", "get", "make", "resolve",
           "parse_spec", "format_spec", "parse_param", "expand_sweep", "split_specs", "parameters",
           "parameters_markdown", "builtin_names", "Variant"]


def register(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator: register a Controller subclass under ``name`` (duplicates rejected)."""

    def deco(cls: type[Controller]) -> type[Controller]:
        _add(name, cls)
        return cls

    return deco


def _add(name: str, cls: Any) -> None:
    if not isinstance(cls, type) or not issubclass(cls, Controller):
        raise TypeError(f"controller {name!r} must be a subclass of mjquad.control.Controller, got {cls!r}")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise ValueError(f"controller {name!r} is already registered (by {_REGISTRY[name].__module__})")
    if name in BUILTIN and f"{cls.__module__}:{cls.__qualname__}" != BUILTIN[name]:
        raise ValueError(f"controller {name!r} is already registered (by {_builtin_module(name)})")
    cls.name = name
    _REGISTRY[name] = cls


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(getattr(ep, "dist", None), "name", None) or "an unknown distribution"
        where = f"entry point {ep.name} = {ep.value} of {dist}"
        if ep.name in _REGISTRY or ep.name in BUILTIN:
            by = _REGISTRY[ep.name].__module__ if ep.name in _REGISTRY else _builtin_module(ep.name)
            _warn(f"{where} skipped: controller {ep.name!r} is already registered (by {by})")
            continue
        try:
            _add(ep.name, ep.load())
        except (Exception, SystemExit) as e:
            why = f"it called sys.exit({e.code!r})" if isinstance(e, SystemExit) else describe(e)
            _BROKEN[ep.name] = f"{where} failed to load ({why})"
            _warn(f"{_BROKEN[ep.name]}; skipped")


def _warn(line: str) -> None:
    warn(line)


def _builtin_module(name: str) -> str:
    return BUILTIN[name].split(":")[0]


def names() -> list[str]:
    """Names of all registered controllers (the built-ins without importing them)."""
    _load()
    return sorted(set(_REGISTRY) | set(BUILTIN))


def get(name: str) -> type[Controller]:
    """The controller class registered as ``name`` (a built-in's module is imported now)."""
    _load()
    if name not in _REGISTRY and name in BUILTIN:
        mod, cls = BUILTIN[name].split(":")
        _add(name, getattr(importlib.import_module(mod), cls))
    try:
        return _REGISTRY[name]
    except KeyError:
        if name in _BROKEN:
            raise ConfigError("controller", f"{name!r} is not available: {_BROKEN[name]}") from None
        raise ConfigError("controller", f"unknown controller {name!r}; expected one of {names()}") from None




def resolve(spec: str, overrides: Mapping[str, Any] | None = None, where: str = "controller",
            *,
            key_where: str | None = None) -> tuple[str, dict[str, Any]]:
    """(name, complete parameter values) of a controller name or spec string with ``overrides``
    on top of the spec's own values. A bad spec or name is a ConfigError naming ``where``, a bad
    key or value one naming ``<key_where>.<key>`` (``key_where`` defaults to ``where``).
    """
    name, over = parse_spec(spec, where)
    try:
        cls = get(name)
    except ConfigError as e:
        raise ConfigError(where, str(e).split(": ", 1)[1]) from None
    return name, _params.resolve(cls, {**over, **(overrides or {})}, key_where or where)


def make(spec: str, params: Mapping[str, Any] | None = None, *, where: str = "controller", key_where: str | None = None,
         **options: Any) -> Controller:
    """A new controller: the one factory, for the command line, scenario files and Python alike.

    Args:
        spec: a registered name or a spec string (``"mpc[horizon_s=1.5]"``).
        params: declared parameter values on top of the spec's (see :mod:`mjquad.control.params`).
        where: the field a bad spec or name is reported under (a ConfigError).
        key_where: the field a bad key or value is reported under, as ``<key_where>.<key>``
            (default ``where``).
        **options: declared parameters (validated like ``params``) or, for a keyword that is not
            one, a construction option of the class (``pd``'s ``attitude_at_physics_rate``, a
            plugin's own argument), passed to its constructor as given.

    The parameter values are checked against the class's declaration (unknown keys, types,
    bounds): the same checks as a scenario file's, so ``make("pd", kp_xy=-1)`` is the one-line
    error that ``controller = "pd[kp_xy=-1]"`` is.
    """
    cls = get(parse_spec(spec, where)[0]) if isinstance(spec, str) else None
    declared = {p.name for p in _params.parameters(cls)} if cls is not None else set()
    extra = {k: v for k, v in options.items() if k not in declared}
    name, values = resolve(spec, {**(params or {}), **{k: v for k, v in options.items() if k in declared}}, where, key_where=key_where)
    return _params.build(get(name), values, key_where or where, **extra)


def expand_sweep(controllers: Sequence[str], sweeps: Sequence[str], where: str = "--sweep") -> list[Variant]:
    """Campaign variants: ``controllers`` (names or specs) with each swept one replaced by one
    :class:`~mjquad.control.params.Variant` per value (every combination for several sweeps of
    one controller), e.g. ``expand_sweep(["pd", "mpc"], ["mpc.horizon_s=0.5,1"])`` →
    ``pd``, ``mpc[horizon_s=0.5]`` (label ``mpc+horizon_s-0.5``), ``mpc[horizon_s=1]``.
    Every variant is validated (name, keys, bounds) before any flies.
    """
    out = _params.expand_sweeps(controllers, sweeps, where)
    for v in out:
        name = parse_spec(v.spec, where)[0]
        resolve(v.spec, where=f"{where} {name}")
    return out


def parameters(name: str) -> tuple[_params.Param, ...]:
    """The declared parameters of controller ``name`` (unit, bounds, default, doc)."""
    return _params.parameters(get(name))


def parameters_markdown() -> str:
    """docs/parameters.md, generated from the declarations of mjquad's own controllers (the
    built-in modules; a plugin's controllers, registered in the same process, are not mjquad's doc).
    """
    return _params.markdown([(n, get(n)) for n in builtin_names()])


def builtin_names() -> list[str]:
    """The names of the controllers mjquad itself registers (:data:`BUILTIN`), sorted."""
    return sorted(BUILTIN)
