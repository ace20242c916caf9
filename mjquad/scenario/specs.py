"""The syntax of controller specs, shared by scenario files and the command line:
``"mpc[horizon_s=1.5,q_xy=20]"`` (a name and parameter overrides), ``--param [CONTROLLER.]KEY=VALUE``
and ``--controllers A,B[...]``. Only the syntax: whether a name and its keys exist is the
controller registry's business (:func:`mjquad.control.resolve`).
"""

from __future__ import annotations

import math
import re
import tomllib
from typing import Any, Mapping

from mjquad.errors import ConfigError

__all__ = [
    "NAME_RE",
    "KEY_RE",
    "NONE_WORD",
    "parse_value",
    "parse_spec",
    "format_value",
    "format_spec",
    "parse_param",
    "split_specs",
    "sweep_values",
]

#: A controller name: letters, digits, '_', '-' (a registered name or an entry point's).
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]*$")


#: A parameter name: a Python identifier.
KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


#: A string value written bare in a spec (no quotes needed).
_BARE_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]*$")


#: The word that clears an optional parameter in a spec or on the command line.
NONE_WORD = "none"


def _split_top(text: str, sep: str = ",") -> list[str]:
    """``text`` split at ``sep`` outside brackets and quotes."""
    out, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        elif ch == sep and depth == 0:
            out.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur))
    return out


def parse_value(text: str) -> Any:
    """A value written in a spec or on the command line: TOML syntax (``1.5``, ``[0.1, 0.2]``,
    ``"x"``, ``true``), or else the text itself as a string (``shifted``, ``none``).
    """
    t = text.strip()
    try:
        return tomllib.loads(f"v = {t}")["v"]
    except tomllib.TOMLDecodeError:
        return t


def parse_spec(text: str, where: str = "controller") -> tuple[str, dict[str, Any]]:
    """``"mpc[horizon_s=1,q_xy=20]"`` → ``("mpc", {"horizon_s": 1, "q_xy": 20})``.

    A plain name gives no overrides. Values are read by :func:`parse_value`; whether the name
    and keys exist is checked by :func:`resolve`, so this needs no registry.
    """
    if not isinstance(text, str):
        raise ConfigError(where, f"expected a controller name or spec such as mpc[horizon_s=1.5], got {text!r}")
    t = text.strip()
    name, _, rest = t.partition("[")
    name = name.strip()
    if not NAME_RE.match(name) or (rest and not rest.endswith("]")) or (not rest and "[" in t):
        raise ConfigError(where, f"expected a controller name or spec such as mpc[horizon_s=1.5,q_xy=20], got {text!r}")
    over: dict[str, Any] = {}
    body = rest[:-1].strip() if rest else ""
    if body:
        for item in _split_top(body):
            key, eq, val = item.partition("=")
            key = key.strip()
            if not eq or not KEY_RE.match(key) or not val.strip():
                raise ConfigError(where, f"expected KEY=VALUE items in {name}[...], got {item.strip()!r} in {text!r}")
            if key in over:
                raise ConfigError(f"{where}.{key}", f"given twice in {text!r}")
            over[key] = parse_value(val)
    return name, over


def format_value(v: Any) -> str:
    """A plain value in spec syntax (what :func:`parse_value` reads back to the same value)."""
    if v is None:
        return NONE_WORD
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else ("-inf" if v < 0 else "nan"))
    if isinstance(v, str):
        if _BARE_RE.match(v) and parse_value(v) == v and v.lower() != NONE_WORD:
            return v
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(format_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} in a controller spec")


def format_spec(name: str, values: Mapping[str, Any] | None = None) -> str:
    """``("mpc", {"horizon_s": 1.5})`` → ``"mpc[horizon_s=1.5]"`` (just the name without values)."""
    if not values:
        return name
    return f"{name}[" + ",".join(f"{k}={format_value(v)}" for k, v in values.items()) + "]"


def parse_param(text: str, where: str = "--param") -> tuple[str | None, str, Any]:
    """``"horizon_s=1.5"`` → ``(None, "horizon_s", 1.5)``; ``"mpc.horizon_s=1.5"`` →
    ``("mpc", "horizon_s", 1.5)`` (the override then applies only to vehicles flying ``mpc``).
    """
    key, eq, val = text.partition("=")
    key = key.strip()
    target, dot, k = key.rpartition(".")
    if not eq or not val.strip() or not KEY_RE.match(k) or (dot and not NAME_RE.match(target)):
        raise ConfigError(where, "expected KEY=VALUE or CONTROLLER.KEY=VALUE, e.g. horizon_s=1.5 or mpc.horizon_s=1.5, "
                                 f"got {text!r}")
    return (target or None), k, parse_value(val)


def split_specs(text: str, where: str = "--controllers") -> list[str]:
    """A comma-separated list of controller names or specs, commas inside ``[...]`` kept:
    ``"pd,mpc[horizon_s=1,q_xy=20]"`` → ``["pd", "mpc[horizon_s=1,q_xy=20]"]``.
    """
    items = [x.strip() for x in _split_top(text)]
    if not all(items):
        raise ConfigError(where, f"expected a comma-separated list of controller names or specs, got {text!r}")
    for x in items:
        parse_spec(x, where)
    return items


def sweep_values(text: str, where: str) -> list[Any]:
    """The values of a sweep (``--sweep KEY=V1,V2,...``'s right side), as :func:`parse_value`
    reads them (commas inside brackets belong to a list value); a ConfigError naming ``where``
    when one is empty or a value is listed twice.
    """
    items = _split_top(text)
    if not text.strip() or any(not x.strip() for x in items):
        raise ConfigError(where, f"expected comma-separated values, got {text!r}")
    vals = [parse_value(x) for x in items]
    if len({format_value(v) for v in vals}) != len(vals):
        raise ConfigError(where, f"a value is listed twice in {text!r}")
    return vals
