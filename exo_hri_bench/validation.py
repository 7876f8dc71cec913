"""Small helpers that make typed configs fail loudly, naming the field that is wrong.

Every config in the package is a frozen dataclass whose ``__post_init__`` calls these helpers, so an
invalid value raises at construction with a message such as ``ICPGParams.gamma_omega must be > 0
(got -1.0)``, and ``from_dict`` refuses unknown keys instead of silently ignoring a typo.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """An invalid configuration value; the message names the config and the field."""


def _name(obj: Any, field: str) -> str:
    return f"{type(obj).__name__}.{field}"


def require_finite(obj: Any, field: str) -> float:
    value = getattr(obj, field)
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{_name(obj, field)} must be a number (got {value!r})") from exc
    if not math.isfinite(x):
        raise ConfigError(f"{_name(obj, field)} must be finite (got {value!r})")
    return x


def require_positive(obj: Any, *fields: str) -> None:
    for field in fields:
        x = require_finite(obj, field)
        if x <= 0.0:
            raise ConfigError(f"{_name(obj, field)} must be > 0 (got {x!r})")


def require_nonnegative(obj: Any, *fields: str) -> None:
    for field in fields:
        x = require_finite(obj, field)
        if x < 0.0:
            raise ConfigError(f"{_name(obj, field)} must be >= 0 (got {x!r})")


def require_in_range(obj: Any, field: str, low: float, high: float) -> None:
    x = require_finite(obj, field)
    if not low <= x <= high:
        raise ConfigError(f"{_name(obj, field)} must lie in [{low}, {high}] (got {x!r})")


def require_less(obj: Any, small: str, large: str) -> None:
    a, b = require_finite(obj, small), require_finite(obj, large)
    if not a < b:
        raise ConfigError(f"{_name(obj, small)} ({a}) must be < {_name(obj, large)} ({b})")


def replace_checked(obj: T, **changes: Any) -> T:
    """``dataclasses.replace`` that refuses unknown fields by name (and re-validates)."""
    valid = {f.name for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    bad = sorted(set(changes) - valid)
    if bad:
        raise ConfigError(f"unknown {type(obj).__name__} field(s) {bad}; valid: {sorted(valid)}")
    return dataclasses.replace(obj, **changes)  # type: ignore[type-var]


def from_dict(cls: type[T], data: Mapping[str, Any], *, source: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, refusing keys it does not define."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source or cls.__name__}: expected a mapping, got {type(data).__name__}")
    known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - known)
    if unknown:
        where = f"{source}: " if source else ""
        raise ConfigError(f"{where}unknown field(s) {unknown} for {cls.__name__}; valid: {sorted(known)}")
    try:
        return cls(**data)
    except TypeError as exc:
        raise ConfigError(f"{source or cls.__name__}: {exc}") from exc
    except ConfigError as exc:
        if not source or str(exc).startswith(source):
            raise
        raise ConfigError(f"{source}: {exc}") from exc


def require_action_scales(owner: str, e_eff_max_j: float, gain_max: float) -> None:
    """The two action scales of the iCPG envs: E_eff,max > 0 J (energy mode), gain_max > 1 (gain mode)."""
    if not (isinstance(e_eff_max_j, int | float) and math.isfinite(e_eff_max_j) and e_eff_max_j > 0):
        raise ConfigError(f"{owner}.e_eff_max_j must be > 0 (got {e_eff_max_j!r})")
    if not (isinstance(gain_max, int | float) and math.isfinite(gain_max) and gain_max > 1):
        raise ConfigError(f"{owner}.gain_max must be > 1 (got {gain_max!r})")


def checked_action(action: Any, owner: str):
    """``action`` as a float64 array of shape (1,); raises ``ValueError`` naming ``owner`` (e.g.
    ``"IndegoEnv.step"``) for another shape or a NaN/inf, before anything in the env changes."""
    import numpy as np

    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.shape != (1,):
        raise ValueError(f"{owner}: action must have shape (1,) (got {np.shape(action)})")
    if not math.isfinite(a[0]):  # one number: math beats a numpy reduction 10 times a second
        raise ValueError(f"{owner}: action contains NaN or inf ({action!r})")
    return a
