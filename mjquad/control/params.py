"""Controller parameters as data: declaration, validation, specs and sweeps.

A controller's user-facing parameters are the fields of a frozen dataclass declared with
:func:`knob`, which records the default, the unit, the bounds and a one-line doc; the class
names it as ``Params`` (:class:`~mjquad.control.base.Controller`). A controller whose
constructor takes several parameter objects names a tuple of dataclasses, passed to the
constructor in that order (their field names must be disjoint). Fields declared without
:func:`knob` (nested gain sets, solver settings) are not parameters: they keep their defaults
and are set from Python only.

Everything that builds a controller from text goes through one implementation here:

- :func:`resolve`: defaults + overrides → the complete, validated values as a plain dict
  (numbers, strings, booleans, lists, ``None``), which is what runs record;
- :func:`build`: a controller from such values (``cls(*groups)``);
- :func:`parse_spec` / :func:`format_spec`: the spec syntax ``mpc[horizon_s=1,q_xy=20]``,
  accepted wherever a controller name is (values in TOML syntax; a bare word is a string;
  ``none`` clears an optional parameter);
- :func:`parse_sweep` / :func:`expand_sweeps`: ``mpc.horizon_s=0.5,1,2`` → variant specs
  ``mpc[horizon_s=0.5]``, … with labels that are plain file names (``mpc+horizon_s-0.5``).

Errors are one-line :class:`~mjquad.errors.ConfigError` naming ``<where>.<key>`` and what was
expected, e.g. ``controller.horizon_s: expected a number in [0.1, 10] s, got 0``.
"""

from __future__ import annotations

import contextvars
import dataclasses
import itertools
import math
import re
import tomllib
import typing
from collections.abc import Mapping, Sequence
from typing import Any

from mjquad.errors import ConfigError
from mjquad.scenario.specs import KEY_RE, NAME_RE, NONE_WORD, format_spec, format_value, parse_spec, sweep_values

__all__ = [
    "KNOB",
    "Interval",
    "Knob",
    "knob",
    "Param",
    "groups",
    "group_parameters",
    "parameters",
    "check_knobs",
    "derive",
    "defaults",
    "coerce",
    "resolve",
    "build",
    "split",
    "values_of",
    "Variant",
    "parse_sweep",
    "label_value",
    "expand_sweeps",
    "knob_like",
    "markdown",
]

#: Key of a knob's :class:`Knob` in its field's metadata.
KNOB = "mjquad.knob"
_INTERVAL_RE = re.compile(r"^([\[(])\s*([^,\s]+)\s*,\s*([^,\s]+)\s*([\])])$")


@dataclasses.dataclass(frozen=True)
class Interval:
    """Bounds of a numeric parameter (each element of a tuple parameter), e.g. ``(0, 10]``."""

    lo: float
    hi: float
    lo_open: bool
    hi_open: bool

    @classmethod
    def parse(cls, text: str) -> Interval:
        """From interval notation such as ``[a, b]``, ``(a, b)`` or ``[a, inf)``."""
        m = _INTERVAL_RE.match(text.strip())
        if not m:
            raise ValueError(f"expected bounds in interval notation such as '(0, 10]', got {text!r}")
        lo, hi = float(m.group(2)), float(m.group(3))
        if not lo <= hi:
            raise ValueError(f"empty interval {text!r}")
        return cls(lo, hi, m.group(1) == "(", m.group(4) == ")")

    def __contains__(self, v: float) -> bool:
        return (v > self.lo if self.lo_open else v >= self.lo) and (v < self.hi if self.hi_open else v <= self.hi)

    def __str__(self) -> str:
        return f"{'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}{')' if self.hi_open else ']'}"


@dataclasses.dataclass(frozen=True)
class Knob:
    """What :func:`knob` records of a parameter: unit (``-`` for none), bounds, one-line doc."""

    unit: str
    doc: str
    bounds: Interval | None


def knob(default: Any, unit: str, bounds: str | None, *, doc: str) -> Any:
    """A dataclass field declaring a user-facing parameter.

    Args:
        default: its default value (a number, bool, str, tuple of numbers, or None for an
            optional parameter, whose default must then be None).
        unit: its unit, ``-`` if it has none.
        bounds: interval notation (``"(0, 10]"``, ``"[1, inf)"``) for numbers (each element of
            a tuple); None for none.
        doc: one line saying what it is.
    """
    interval = None if bounds is None else Interval.parse(bounds)
    return dataclasses.field(default=default, metadata={KNOB: Knob(unit, doc, interval)})


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter of a controller, as :func:`parameters` lists it.

    Attributes:
        name: the key (``horizon_s``).
        kind: ``float``, ``int``, ``bool``, ``str`` or ``tuple`` (of floats).
        optional: whether None is allowed (clears it).
        default: the controller's default (a plain value, tuples as lists).
        unit, bounds, doc: from the declaration.
        group: index of its dataclass in the controller's ``Params`` tuple.
    """

    name: str
    kind: str
    optional: bool
    default: Any
    unit: str
    bounds: Interval | None
    doc: str
    group: int

    def expected(self) -> str:
        """What a value must be, for messages (``a number in [0.1, 10] s``)."""
        unit = "" if self.unit in ("-", "") else f" {self.unit}"
        what = {"float": "a number", "int": "an integer", "bool": "true or false", "str": "a string",
                "tuple": "a list of numbers"}[self.kind]
        if self.bounds is not None:
            what += (" each" if self.kind == "tuple" else "") + f" in {self.bounds}"
        what += unit if self.kind != "bool" else ""
        return what + (f" or {NONE_WORD}" if self.optional else "")


def groups(cls: type) -> tuple[type, ...]:
    """The parameter dataclasses of controller class ``cls`` (``()``: it has none)."""
    p = cls.Params
    if p is None:
        return ()
    return tuple(p) if isinstance(p, tuple) else (p,)


_CACHE: dict[type, tuple[Param, ...]] = {}
_GROUP_CACHE: dict[type, tuple[Param, ...]] = {}
#: True while :func:`derive` builds a parameter object from validated ones.
_DERIVING: contextvars.ContextVar[bool] = contextvars.ContextVar("mjquad_params_deriving", default=False)


def group_parameters(g: type, group: int = 0) -> tuple[Param, ...]:
    """The knobs of parameter dataclass ``g``, in declaration order (``group``: its index in a
    controller's ``Params``).
    """
    if (g, group) in _GROUP_CACHE:
        return _GROUP_CACHE[(g, group)]
    if not (dataclasses.is_dataclass(g) and isinstance(g, type)):
        raise TypeError(f"expected a parameter dataclass, got {g!r}")
    hints = typing.get_type_hints(g)
    out: list[Param] = []
    for f in dataclasses.fields(g):
        k = f.metadata.get(KNOB)
        if k is None:
            continue
        kind, optional = _kind(hints[f.name], f"{g.__name__}.{f.name}")
        if optional and f.default is not None:
            raise TypeError(f"{g.__name__}.{f.name}: an optional parameter must default to None")
        out.append(Param(f.name, kind, optional, _plain(f.default), k.unit, k.bounds, k.doc, group))
    _GROUP_CACHE[(g, group)] = tuple(out)
    return _GROUP_CACHE[(g, group)]


def parameters(cls: type) -> tuple[Param, ...]:
    """The parameters of controller class ``cls``, in declaration order (checked once)."""
    if cls in _CACHE:
        return _CACHE[cls]
    out: list[Param] = []
    for gi, g in enumerate(groups(cls)):
        if not (dataclasses.is_dataclass(g) and isinstance(g, type)):
            raise TypeError(f"{cls.__name__}.Params: expected dataclasses, got {g!r}")
        for p in group_parameters(g, gi):
            if any(q.name == p.name for q in out):
                raise TypeError(f"{cls.__name__}.Params: parameter {p.name!r} is declared twice")
            out.append(p)
    _CACHE[cls] = tuple(out)
    return _CACHE[cls]


def check_knobs(obj: Any, where: str) -> None:
    """Every knob of parameter dataclass instance ``obj`` against its declaration (kind, bounds,
    optional): ConfigError ``<where>.<name>: expected …``. Call it first in ``__post_init__``,
    which then checks only what relates fields to each other: the bounds are declared once, in
    :func:`knob`, and hold however the object is made (text, :func:`build` or Python). Values
    made by :func:`derive` are not checked again.
    """
    if _DERIVING.get():
        return
    for p in group_parameters(type(obj)):
        v = getattr(obj, p.name)
        if p.kind != "str" and isinstance(v, str):  # text is read as a value only from specs and files
            raise ConfigError(f"{where}.{p.name}", f"expected {p.expected()}, got {v!r}")
        coerce(p, v, f"{where}.{p.name}")


def derive(obj: Any, **changes: Any) -> Any:
    """``dataclasses.replace(obj, **changes)`` for values the code derives from validated ones
    (a controller fitted to its vehicle, :mod:`mjquad.control.authority`): the declared bounds
    are those of what a user asks for, so they are not applied to the derived values (a horizon
    stretched by 1/λ may exceed the bound a user's horizon has); the class's other checks run.
    """
    token = _DERIVING.set(True)
    try:
        return dataclasses.replace(obj, **changes)
    finally:
        _DERIVING.reset(token)


def _kind(tp: Any, where: str) -> tuple[str, bool]:
    args = typing.get_args(tp)
    optional = type(None) in args
    if optional:
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"{where}: unsupported parameter type {tp!r}")
        tp = rest[0]
    if typing.get_origin(tp) is tuple:
        return "tuple", optional
    if tp in (float, int, bool, str):
        return tp.__name__, optional
    raise TypeError(f"{where}: unsupported parameter type {tp!r} (float, int, bool, str, tuple[float, ...])")


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def _num(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(float(x))


def defaults(cls: type) -> dict[str, Any]:
    """The default values of controller class ``cls``'s parameters."""
    return {p.name: p.default for p in parameters(cls)}


def coerce(p: Param, v: Any, field: str) -> Any:
    """``v`` as a value of parameter ``p`` (a plain value), or ConfigError naming ``field``.

    A string for a non-string parameter is read as text (TOML syntax; ``none``), so values from
    specs, the command line and scenario tables are treated alike.
    """
    bad = ConfigError(field, f"expected {p.expected()}, got {v!r}")
    if isinstance(v, str) and p.kind != "str":
        if p.optional and v.strip().lower() == NONE_WORD:
            return None
        try:
            v = tomllib.loads(f"v = {v}")["v"]
        except tomllib.TOMLDecodeError:
            raise bad from None
    if v is None:
        if p.optional:
            return None
        raise bad
    if p.kind == "bool":
        if not isinstance(v, bool):
            raise bad
        return v
    if p.kind == "str":
        if not isinstance(v, str):
            raise bad
        return None if p.optional and v.lower() == NONE_WORD else v
    if p.kind == "tuple":
        if not isinstance(v, (list, tuple)) or not all(_is_number(x) for x in v):
            raise bad
        vals = [float(x) for x in v]
    elif p.kind == "int":
        if not _is_number(v) or not float(v).is_integer():
            raise bad
        vals = [int(v)]
    else:
        if not _is_number(v):
            raise bad
        vals = [float(v)]
    if not all(math.isfinite(x) for x in vals) or (p.bounds is not None and not all(x in p.bounds for x in vals)):
        raise bad
    return vals if p.kind == "tuple" else vals[0]


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def resolve(cls: type, overrides: Mapping[str, Any] | None = None, where: str = "controller") -> dict[str, Any]:
    """The complete parameter values of controller class ``cls`` with ``overrides`` applied.

    Unknown keys and values of the wrong type or out of bounds raise a ConfigError naming
    ``<where>.<key>``. The result is a plain dict (JSON- and TOML-ready, tuples as lists, in
    declaration order); :func:`build` makes the controller from it.
    """
    ps = {p.name: p for p in parameters(cls)}
    out = defaults(cls)
    for k, v in (overrides or {}).items():
        if k not in ps:
            if not ps:
                raise ConfigError(f"{where}.{k}", f"unknown parameter: {cls.name or cls.__name__} has no parameters")
            raise ConfigError(f"{where}.{k}",
                              f"unknown parameter of {cls.name or cls.__name__}; expected one of {list(ps)}")
        out[k] = coerce(ps[k], v, f"{where}.{k}")
    return out


def build(cls: type, values: Mapping[str, Any] | None = None, where: str = "controller", **options: Any):
    """A new controller of class ``cls`` with the parameter ``values`` (defaults for those
    missing), validated by :func:`resolve` and then by the dataclasses themselves; a
    cross-field error of theirs (``mpc.control_horizon_s: …``) is reported as ``<where>.<key>``.
    ``options``: construction keywords that are not parameters, passed to the constructor.
    """
    vals = resolve(cls, values, where)
    try:
        return cls(*split(cls, vals), **options)
    except ConfigError as e:
        key = e.field.rsplit(".", 1)[-1]
        if key in vals:
            msg = str(e)[len(e.field) + 2:] if str(e).startswith(e.field + ": ") else str(e)
            raise ConfigError(f"{where}.{key}", msg) from None
        raise


def split(cls: type, values: Mapping[str, Any]) -> tuple[Any, ...]:
    """The parameter dataclass instances of controller class ``cls`` (its ``Params``, in order)
    for complete ``values`` (as :func:`resolve` returns them); fields that are not knobs keep
    their defaults. The dataclasses' own checks run (ConfigError).
    """
    gs = groups(cls)
    per: list[dict[str, Any]] = [{} for _ in gs]
    for p in parameters(cls):
        v = values[p.name]
        per[p.group][p.name] = tuple(v) if isinstance(v, list) else v
    return tuple(g(**kw) for g, kw in zip(gs, per))


def values_of(cls: type, objs: Sequence[Any]) -> dict[str, Any]:
    """The knob values held by parameter dataclass instances ``objs`` of controller class
    ``cls`` (the inverse of :func:`split`), as a plain dict.
    """
    return {p.name: _plain(getattr(objs[p.group], p.name)) for p in parameters(cls)}


# ----------------------------------------------------------------------------- spec strings

# ----------------------------------------------------------------------------- sweeps

@dataclasses.dataclass(frozen=True)
class Variant:
    """One controller of a campaign: ``spec`` flies it (``mpc[horizon_s=0.5]``), ``label``
    names it in tables and directories (``mpc+horizon_s-0.5``, a plain file name).
    """

    spec: str
    label: str


def parse_sweep(text: str, where: str = "--sweep") -> tuple[str, str, list[Any]]:
    """``"mpc.horizon_s=0.5,1,2"`` → ``("mpc", "horizon_s", [0.5, 1, 2])`` (values as
    :func:`parse_value` reads them; commas inside brackets belong to a list value).
    """
    key, eq, val = text.partition("=")
    target, dot, k = key.strip().rpartition(".")
    if not eq or not dot or not NAME_RE.match(target) or not KEY_RE.match(k):
        raise ConfigError(where, f"expected CONTROLLER.KEY=V1,V2,..., e.g. mpc.horizon_s=0.5,1,2, got {text!r}")
    return target, k, sweep_values(val, f"{where} {target}.{k}")


def label_value(v: Any) -> str:
    """A value as it appears in a variant's label (only letters, digits, '.', '_', '-')."""
    if isinstance(v, (list, tuple)):
        return "_".join(label_value(x) for x in v)
    return re.sub(r"[^A-Za-z0-9._-]", "_", format_value(v).strip('"'))


def expand_sweeps(controllers: Sequence[str], sweeps: Sequence[str], where: str = "--sweep") -> list[Variant]:
    """The campaign's controllers with the swept ones replaced by their variants.

    Each sweep ``CONTROLLER.KEY=V1,V2,...`` varies one parameter; several sweeps of one
    controller give every combination (in the order given, the first varying slowest). A swept
    controller not in ``controllers`` is appended; a controller not swept stays as it is.
    Values are not validated here (see :func:`mjquad.control.expand_sweep`).
    """
    per: dict[str, list[tuple[str, list[Any]]]] = {}
    for s in sweeps:
        target, key, vals = parse_sweep(s, where)
        if any(k == key for k, _ in per.get(target, [])):
            raise ConfigError(f"{where} {target}.{key}", "swept twice; give all its values in one --sweep")
        per.setdefault(target, []).append((key, vals))
    names = [parse_spec(c, "--controllers")[0] for c in controllers]
    order = list(controllers) + [t for t in per if t not in names]
    out: list[Variant] = []
    for c in order:
        name, base = parse_spec(c, "--controllers")
        if name not in per:
            out.append(Variant(format_spec(name, base), _label(name, base)))
            continue
        keys = [k for k, _ in per[name]]
        for combo in itertools.product(*[vals for _, vals in per[name]]):
            over = {**base, **dict(zip(keys, combo))}
            out.append(Variant(format_spec(name, over), _label(name, over)))
    labels = [v.label for v in out]
    for lab in labels:
        if labels.count(lab) > 1:
            raise ConfigError(where, f"two variants would both be labelled {lab!r}; list each controller or value once")
    return out


def _label(name: str, values: Mapping[str, Any]) -> str:
    return "+".join([name, *(f"{k}-{label_value(v)}" for k, v in values.items())])


def knob_like(base: type, name: str, default: Any) -> Any:
    """The knob ``name`` of dataclass ``base`` with another default, for a subclass that is the
    same parameters with a controller's own defaults (unit, bounds and doc stay declared once).
    """
    (f,) = [f for f in dataclasses.fields(base) if f.name == name]
    return dataclasses.field(default=default, metadata=f.metadata)


# ----------------------------------------------------------------------------- documentation

def markdown(controllers: Sequence[tuple[str, type]]) -> str:
    """docs/parameters.md: one table per controller (name, class) of its parameters."""
    out = [
        "# Controller parameters",
        "",
        ("<!-- generated from the parameter dataclasses by mjquad.control.parameters_markdown(); "
         "tests/test_params.py checks it is up to date -->"),
        "",
        "Every controller's user-facing parameters, with unit, default and bounds. Set them:",
        "",
        "- per vehicle in a scenario file: `controller = { name = \"mpc\", horizon_s = 1.5 }` (or the spec",
        "  string `controller = \"mpc[horizon_s=1.5]\"`);",
        "- for a whole run: `mjquad run square --controller \"mpc[horizon_s=1.5]\"`, or `--param horizon_s=1.5`",
        "  (every vehicle's controller) and `--param mpc.horizon_s=1.5` (only the vehicles flying `mpc`),",
        "  repeatable, on top of the scenario's values;",
        "- as a controller spec wherever a controller name is accepted: `mpc[horizon_s=1,q_xy=20]`.",
        "",
        "Values are in TOML syntax (`1.5`, `[0.1, 0.2]`, `true`); a bare word is a string; `none` clears an",
        "optional parameter. Bounds are intervals: `(0, 10]` excludes 0 and includes 10; a value outside",
        "them, or a key the controller does not declare, is a one-line error naming `controller.<key>`",
        "(exit 2, nothing written). A run records the complete values it flew in `scenario.toml` (so",
        "`mjquad render` and a re-run of that file rebuild the same controllers) and in `metrics.json`",
        "(`controllers.<vehicle>.params`).",
        "",
        "Gains derived from the vehicle (the PD's altitude gains per kilogram, the MPC's limits in newtons)",
        "are derived again at each reset from these values. Nested gain sets and solver settings",
        "(`MPCParams.attitude`, `MPCParams.solver`) are not parameters: they are set from Python only.",
    ]
    for name, cls in controllers:
        ps = parameters(cls)
        gs = ", ".join(f"`{g.__module__}.{g.__qualname__}`" for g in groups(cls))
        out += ["", f"## `{name}`", ""]
        if not ps:
            out.append("No parameters.")
            continue
        out += [f"Declared in {gs}.", "", "| parameter | unit | default | bounds | what |", "|---|---|---|---|---|"]
        for p in ps:
            bounds = "" if p.bounds is None else str(p.bounds)
            kind = p.kind + (", optional" if p.optional else "")
            doc = p.doc.replace("|", "\\|")
            out.append(f"| `{p.name}` | {p.unit} | `{format_value(p.default)}` | {bounds} ({kind}) | {doc} |")
    return "\n".join(out) + "\n"
