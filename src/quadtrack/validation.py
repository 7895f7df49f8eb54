"""Small helpers that turn bad input into errors naming the field and what is allowed."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any


class ConfigError(ValueError):
    """A scenario or parameter value is invalid; the message names the field."""


def require_positive(field: str, value: float) -> float:
    """Return ``value`` as float if it is finite and > 0, else raise ConfigError."""
    v = require_finite(field, value)
    if v <= 0.0:
        raise ConfigError(f"{field} must be > 0, got {value!r}")
    return v


def require_nonnegative(field: str, value: float) -> float:
    """Return ``value`` as float if it is finite and >= 0."""
    v = require_finite(field, value)
    if v < 0.0:
        raise ConfigError(f"{field} must be >= 0, got {value!r}")
    return v


def require_finite(field: str, value: Any) -> float:
    """Return ``value`` as a finite float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{field} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{field} must be finite, got {value!r}")
    return v


def require_choice(field: str, value: Any, allowed: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``allowed``."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ConfigError(f"{field} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


def require_vector(field: str, value: Any, n: int) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``n`` finite floats."""
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ConfigError(f"{field} must be a list of {n} numbers, got {value!r}")
    return tuple(require_finite(f"{field}[{i}]", v) for i, v in enumerate(value))


def reject_unknown(section: str, table: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Raise if ``table`` has keys outside ``allowed`` (catches typos in scenario files)."""
    allowed = tuple(allowed)
    for key in table:
        if key not in allowed:
            name = f"{section}.{key}" if section else key
            raise ConfigError(f"unknown field {name!r}; allowed: {', '.join(sorted(allowed))}")
