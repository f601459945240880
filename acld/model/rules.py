"""The configuration's value checks, shared by the document's (:mod:`acld.model.config`)
and the patches' (:mod:`acld.model.patches`): a table, its known keys, a number within its
range; every failure one :class:`acld.errors.ConfigError` line naming the dotted key.
"""

from __future__ import annotations

import math
import re
import reprlib
from typing import Any

from acld.errors import ConfigError

# Values shown in messages are abbreviated, so that every message stays one short line.
_SHOW = reprlib.Repr()
_SHOW.maxstring = _SHOW.maxother = 40
_SHOW.maxlevel = 3
_PLAIN_KEY = re.compile(r"[A-Za-z0-9_-]{1,40}")


def _table(data: Any, key: str) -> dict:
    if not isinstance(data, dict):
        raise ConfigError(key, f"must be a table, got {type(data).__name__}")
    return data


def _known(data: dict, key: str, allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        prefix = f"{key}." if key else ""
        raise ConfigError(f"{prefix}{_key(unknown[0])}",
                          f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _shown(value: Any) -> str:
    try:
        return _SHOW.repr(value)
    except RecursionError:
        return f"<deeply nested {type(value).__name__}>"


def _key(name: str) -> str:
    return name if _PLAIN_KEY.fullmatch(name) else _shown(name)


def _number(data: dict, key: str, name: str, *, positive: bool = True,
            default: float | None = None, within: tuple[float, float] | None = None,
            unit: str = "") -> float:
    full = f"{key}.{name}" if key else name
    if name not in data:
        if default is not None:
            return default
        raise ConfigError(full, "is required")
    value = data[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(full, f"must be a number, got {type(value).__name__} {_shown(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise ConfigError(full, f"must be a finite number (got an integer of "
                                f"{len(str(abs(value)))} digits)") from None
    if not math.isfinite(value):
        raise ConfigError(full, f"must be finite (got {value})")
    if positive and value <= 0:
        raise ConfigError(full, f"must be positive (got {value:g})")
    if within is not None:
        _within(full, value, within, unit)
    return value


def _within(full: str, value: float, bounds: tuple[float, float], unit: str,
            label: str = "") -> None:
    low, high = bounds
    if not low <= abs(value) <= high:
        unit = f" {unit}" if unit else ""
        raise ConfigError(full, f"{label}must be within {low:g}..{high:g}{unit} "
                                f"(got {value:g})")



def _unresolved(data: dict, key: str) -> None:
    # `material` and `data` are expanded when a file is read (acld.io.materials).
    for name in ("material", "data", "terms"):
        if name in data:
            raise ConfigError(f"{key}.{name}", "is resolved when a configuration file is "
                                               "read (load_config or loads_config), not by "
                                               "parse_config")
