"""Configuration: frozen dataclasses loaded from TOML and validated on load.

Every section is a frozen dataclass whose fields carry their default, unit, range and
documentation in ``dataclasses.field(metadata=...)`` (see :func:`param`). The defaults
are the documentation: ``insbench config --scenario NAME`` prints them resolved.

An error names the key, the value and what was expected::

    ConfigError: drive.cruise_speed_mps = -1.0: expected a number > 0
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class BenchFailure(RuntimeError):
    """A run that could not give a valid result (the physics diverged, the car did not drive).

    Not the user's input: the CLI prints it as one line and exits with code 1.
    """


class ConfigError(ValueError):
    """A configuration value is missing, unknown, malformed or out of range."""

    def __init__(self, key: str, value: Any, expected: str):
        self.key, self.value, self.expected = key, value, expected
        shown = repr(value) if not isinstance(value, float) else f"{value:g}"
        super().__init__(f"{key} = {shown}: expected {expected}")

    def __reduce__(self):  # noqa: ANN204 - raised in a process pool's worker, re-raised here
        return type(self), (self.key, self.value, self.expected)


#: The largest lever-arm component (m) of a point on the car from its IMU (an aid's sensor).
MAX_LEVER_M = 10.0


def check_lever(key: str, lever: Sequence[float]) -> None:
    """Refuse a lever arm (m, body FRD) with a component beyond :data:`MAX_LEVER_M`."""
    if any(not abs(x) <= MAX_LEVER_M for x in lever):
        raise ConfigError(
            key, list(lever), f"a point on the car: each component within +-{MAX_LEVER_M:g} m "
            "of the IMU (body FRD)",
        )  # fmt: skip


def steps_per_sample(rate_hz: float, dt: float) -> int:
    """Physics steps of ``dt`` (s) per sample at ``rate_hz`` (> 0); 0 where no whole number."""
    ratio = 1.0 / (rate_hz * dt)
    k = round(ratio)
    return k if k >= 1 and abs(ratio - k) <= 1e-6 * ratio else 0


def param(
    default: Any,
    doc: str,
    *,
    unit: str = "",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: Sequence[Any] | None = None,
) -> Any:
    """Return a documented, range-checked dataclass field."""
    meta = {"doc": doc, "unit": unit, "gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices}
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults (configs are frozen)")
    return dataclasses.field(default=default, metadata=meta)


_BOUNDS = (
    ("gt", ">", lambda v, b: v > b),
    ("ge", ">=", lambda v, b: v >= b),
    ("lt", "<", lambda v, b: v < b),
    ("le", "<=", lambda v, b: v <= b),
)


def _check_range(key: str, value: Any, meta: Mapping[str, Any]) -> None:
    """Raise a ConfigError if ``value`` (a number or a tuple of numbers) is outside the bounds."""
    values = [float(x) for x in value] if isinstance(value, tuple) else [float(value)]
    active = [(text, meta[name], op) for name, text, op in _BOUNDS if meta.get(name) is not None]
    if not all(op(v, b) for _, b, op in active for v in values):
        expected = " and ".join(f"{t} {b:g}" for t, b, _ in active)
        raise ConfigError(key, value, f"a number {expected}")


def _coerce(key: str, value: Any, tp: Any) -> Any:
    """Check ``value`` against the annotation ``tp``; ints are accepted for floats."""
    origin = typing.get_origin(tp)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, value, "a number")
        if not math.isfinite(value):
            raise ConfigError(key, value, "a finite number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, value, "an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, value, "true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(key, value, "a string")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, value, "a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(f"{key}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(key, value, f"a list of {len(args)} values")
        return tuple(
            _coerce(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(key, value, args[0])
    raise TypeError(f"unsupported config type {tp!r} for {key}")


def from_dict(cls: type[T], data: Mapping[str, Any], prefix: str = "") -> T:
    """Build the frozen dataclass ``cls`` from a nested mapping, validating every key."""
    if not isinstance(data, Mapping):
        raise ConfigError(prefix.rstrip(".") or "<root>", data, "a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for k in data:
        if k not in fields:
            where = f"[{prefix.rstrip('.')}]" if prefix else "the top level"
            raise ConfigError(
                f"{prefix}{k}", data[k], f"a known key of {where}: {', '.join(fields)}"
            )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        key = f"{prefix}{name}"
        tp = hints[name]
        if dataclasses.is_dataclass(tp):
            kwargs[name] = from_dict(tp, data.get(name, {}), key + ".")  # type: ignore[arg-type]
            continue
        if name not in data:
            continue
        value = _coerce(key, data[name], tp)
        meta = f.metadata
        if meta.get("choices") is not None and value not in meta["choices"]:
            raise ConfigError(key, value, "one of " + ", ".join(map(repr, meta["choices"])))
        if (
            isinstance(value, (int, float, tuple))
            and not isinstance(value, bool)
            and value is not None
        ):
            if not (
                isinstance(value, tuple) and not all(isinstance(v, (int, float)) for v in value)
            ):
                _check_range(key, value, meta)
        kwargs[name] = value
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        check()
    return obj


def to_dict(obj: Any) -> dict[str, Any]:
    """Nested plain-data view of a config dataclass (tuples become lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def dumps_toml(data: Mapping[str, Any], _prefix: str = "") -> str:
    """Serialise nested tables of scalars and lists to TOML (enough for our configs)."""
    lines = []
    tables = []
    for k, v in data.items():
        if isinstance(v, Mapping):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in tables:
        name = f"{_prefix}{k}"
        lines.append(f"\n[{name}]")
        lines.append(dumps_toml(v, name + ".").strip("\n"))
    return "\n".join(lines).strip("\n") + "\n"


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a syntax error becomes a one-line :class:`ConfigError`.

    UTF-8, with or without the byte-order mark that some Windows editors write.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError("file", str(p), "an existing TOML file") from None
    except OSError as exc:
        raise ConfigError("file", str(p), f"a readable TOML file ({exc.strerror})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ConfigError(
            "file", str(p), f"UTF-8 text (byte 0x{data[exc.start]:02x} at line {line} is not)"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("file", str(p), f"valid TOML ({exc})") from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``section.key=value``; the value is read as TOML, else taken as a string."""
    if "=" not in text:
        raise ConfigError("--set", text, "section.key=value")
    path, raw = text.split("=", 1)
    keys = [k.strip() for k in path.strip().split(".")]
    if not all(keys):
        raise ConfigError("--set", text, "section.key=value")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return keys, value


def apply_overrides(data: Mapping[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    """Return a deep copy of ``data`` with each ``section.key=value`` override applied."""
    out = _deepcopy(data)
    for text in sets:
        keys, value = parse_override(text)
        node = out
        for k in keys[:-1]:
            nxt = node.setdefault(k, {})
            if not isinstance(nxt, dict):
                raise ConfigError(".".join(keys), value, f"{k} to be a table")
            node = nxt
        node[keys[-1]] = value
    return out


def _deepcopy(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _deepcopy(v) if isinstance(v, Mapping) else v for k, v in d.items()}


def flat_diff(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[tuple[str, Any, Any]]:
    """List the dotted keys whose values differ between two nested configs: ``(key, a, b)``.

    A key that one of them lacks has None on that side. In sorted key order.
    """

    def flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in d.items():
            if isinstance(v, Mapping):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    fa, fb = flat(a), flat(b)
    keys = sorted(fa.keys() | fb.keys())
    return [(k, fa.get(k), fb.get(k)) for k in keys if fa.get(k) != fb.get(k)]


def describe(cls: type, prefix: str = "") -> list[tuple[str, Any, str, str]]:
    """Flat (key, default, unit, doc) rows for a config dataclass, for docs and ``--help``."""
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            rows += describe(tp, f"{prefix}{f.name}.")  # type: ignore[arg-type]
        else:
            rows.append(
                (
                    f"{prefix}{f.name}",
                    f.default,
                    f.metadata.get("unit", ""),
                    f.metadata.get("doc", ""),
                )
            )
    return rows
