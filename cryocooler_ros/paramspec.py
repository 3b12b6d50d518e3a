"""Parameter specifications shared by the pure core and the ROS nodes.

Every tunable number lives in ``config/*.yaml`` (ROS 2 params-file format). Each concern declares its parameters
once as a tuple of :class:`ParamSpec`; the core validates a dict against it (:func:`validate_params`) and the node
turns the same specs into ``ParameterDescriptor`` objects with ranges, so a bad value is refused with the same
reason in both places.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import ConfigError, RangeError

__all__ = ["ParamSpec", "check_value", "defaults", "flatten", "validate_params"]

_TYPES: dict[str, tuple[type, ...]] = {
    "float": (float, int),
    "int": (int,),
    "bool": (bool,),
    "str": (str,),
    "float_array": (list, tuple),
    "str_array": (list, tuple),
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: dotted name, type, default, inclusive range, unit and a one-line description.

    ``kind`` is one of ``float``, ``int``, ``bool``, ``str``, ``float_array``, ``str_array``.
    ``choices`` restricts a ``str``.
    ``read_only`` parameters cannot change after start-up.
    """

    name: str
    kind: str
    default: Any
    description: str
    unit: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = field(default_factory=tuple)
    read_only: bool = False

    def describe_range(self) -> str:
        """Human-readable allowed range, e.g. ``[0, 5] A``."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        return f"[{lo}, {hi}]" + (f" {self.unit}" if self.unit else "")


def check_value(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` converted to the spec's type, or raise :class:`RangeError`/:class:`ConfigError`."""
    allowed = _TYPES[spec.kind]
    if isinstance(value, bool) and spec.kind != "bool":
        raise ConfigError(f"{spec.name}: expected {spec.kind}, got bool {value!r}")
    if not isinstance(value, allowed):
        raise ConfigError(f"{spec.name}: expected {spec.kind}, got {type(value).__name__} {value!r}")
    if spec.kind == "float":
        value = float(value)
        _check_number(spec, value)
    elif spec.kind == "int":
        _check_number(spec, value)
    elif spec.kind == "float_array":
        out = []
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise ConfigError(f"{spec.name}[{i}]: expected a number, got {item!r}")
            out.append(float(item))
            _check_number(spec, out[-1], f"{spec.name}[{i}]")
        value = out
    elif spec.kind == "str_array":
        if not all(isinstance(item, str) for item in value):
            raise ConfigError(f"{spec.name}: expected a list of strings, got {value!r}")
        value = list(value)
    elif spec.kind == "str" and spec.choices and value not in spec.choices:
        raise RangeError(f"{spec.name}: {value!r} is not {spec.describe_range()}")
    return value


def _check_number(spec: ParamSpec, value: float, label: str | None = None) -> None:
    label = label or spec.name
    if not math.isfinite(value):
        raise RangeError(f"{label}: {value!r} is not finite; allowed {spec.describe_range()}")
    if (spec.min is not None and value < spec.min) or (spec.max is not None and value > spec.max):
        raise RangeError(f"{label}: {value!r} is outside {spec.describe_range()}")


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested YAML mappings into dotted names, as ROS 2 does for a params file."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        if not isinstance(key, str):
            raise ConfigError(f"{prefix}{key!r}: parameter names must be strings")
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """The default value of every spec, by name."""
    return {s.name: s.default for s in specs}


def validate_params(
    values: Mapping[str, Any], specs: Iterable[ParamSpec], *, require_all: bool = True, where: str = ""
) -> dict[str, Any]:
    """Check a flat dict against ``specs``: unknown keys, missing keys (if ``require_all``), types and ranges.

    Returns a new dict with every spec's value (defaults filled in when ``require_all`` is False).
    Raises :class:`ConfigError` or :class:`RangeError` naming the first offending key (and ``where``).
    """
    by_name = {s.name: s for s in specs}
    ctx = f"{where}: " if where else ""
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        raise ConfigError(f"{ctx}unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(by_name))}")
    missing = sorted(set(by_name) - set(values))
    if require_all and missing:
        raise ConfigError(f"{ctx}missing parameter(s) {', '.join(missing)}")
    out = {}
    for name, spec in by_name.items():
        raw = values.get(name, spec.default)
        try:
            out[name] = check_value(spec, raw)
        except (ConfigError, RangeError) as exc:
            raise type(exc)(f"{ctx}{exc}") from None
    return out
