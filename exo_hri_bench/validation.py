"""Small helpers that make typed configs fail loudly, naming the field that is wrong.

Every config in the package is a frozen dataclass whose ``__post_init__`` calls these helpers, so an
invalid value raises at construction with a message such as ``ICPGParams.gamma_omega must be > 0
(got -1.0)``, and ``from_dict`` refuses unknown keys instead of silently ignoring a typo.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")


class ConfigError(ValueError):
    """An invalid configuration value; the message names the config and the field."""


def _name(obj: Any, field: str) -> str:
    return f"{type(obj).__name__}.{field}"


def is_real(value: Any) -> bool:
    """A real number: Python's or numpy's ints and floats, never a bool, a string or an array."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def require_finite(obj: Any, field: str) -> float:
    value = getattr(obj, field)
    if not is_real(value):
        # "1.5" would pass float() and stay a string, failing far from the config that let it in
        raise ConfigError(f"{_name(obj, field)} must be a real number (got {value!r} of type {type(value).__name__})")
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(f"{_name(obj, field)} must be finite (got {value!r})")
    return x


@dataclasses.dataclass(frozen=True)
class Bounds:
    """The physical range of a numeric config field, declared beside it with :func:`bounded`."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    integer: bool = False

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{unit}"

    def check(self, obj: Any, field: str) -> None:
        value = getattr(obj, field)
        if self.integer and not (isinstance(value, numbers.Integral) and is_real(value)):
            raise ConfigError(f"{_name(obj, field)} must be a whole number in {self.describe()} "
                              f"(got {value!r} of type {type(value).__name__})")
        x = require_finite(obj, field)
        if not ((self.low < x) if self.low_open else (self.low <= x)) or x > self.high:
            raise ConfigError(f"{_name(obj, field)} must lie in {self.describe()} (got {value!r})")


def bounded(default: Any = dataclasses.MISSING, low: float = -math.inf, high: float = math.inf, unit: str = "",
            *, low_open: bool = False, integer: bool = False) -> Any:
    """A dataclass field whose value must be a real number (a whole one with ``integer``) in
    [low, high] (``(low, high]`` with ``low_open``); :func:`check_bounds` enforces it."""
    return dataclasses.field(default=default, metadata={"bounds": Bounds(low, high, unit, low_open, integer)})


def check_bounds(obj: Any) -> None:
    """Check every :func:`bounded` field of dataclass ``obj``, raising :class:`ConfigError` for the first
    that is not a number of its declared range (the message names the field and the range)."""
    for f in dataclasses.fields(obj):
        b = f.metadata.get("bounds")
        if b is not None:
            b.check(obj, f.name)


def field_bounds(cls: Any, field: str) -> Bounds:
    """The declared :class:`Bounds` of ``cls.field``."""
    return next(f.metadata["bounds"] for f in dataclasses.fields(cls) if f.name == field)


def require_text(obj: Any, field: str, max_len: int = 10_000, *, nonempty: bool = False) -> None:
    """A string field (a name, a description) of bounded length."""
    value = getattr(obj, field)
    if not isinstance(value, str):
        raise ConfigError(f"{_name(obj, field)} must be a string (got {value!r} of type {type(value).__name__})")
    if len(value) > max_len or (nonempty and not value):
        raise ConfigError(f"{_name(obj, field)} must be a {'non-empty ' if nonempty else ''}string of at most "
                          f"{max_len} characters (got {len(value)})")


def require_instance(value: Any, cls: type, what: str, *, optional: bool = True) -> None:
    """``value`` is a ``cls`` (or ``None`` when ``optional``): a config object, not a dict or a string."""
    if not (isinstance(value, cls) or (optional and value is None)):
        raise ConfigError(f"{what} must be a {cls.__name__}{' or None' if optional else ''} "
                          f"(got {type(value).__name__})")


def require_choice(obj: Any, field: str, choices: tuple[str, ...]) -> None:
    value = getattr(obj, field)
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{_name(obj, field)} must be one of {choices} (got {value!r})")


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


#: Largest action scales: E_eff beyond 10 kJ drives ω far past the iCPG's barrier (ψ_ω·E ≫ ω_max).
MAX_E_EFF_J = 1e4
MAX_GAIN = 1e4


def require_action_scales(owner: str, e_eff_max_j: float, gain_max: float) -> None:
    """The two action scales of the iCPG envs: E_eff,max > 0 J (energy mode), gain_max > 1 (gain mode)."""
    if not (is_real(e_eff_max_j) and 0 < e_eff_max_j <= MAX_E_EFF_J):
        raise ConfigError(f"{owner}.e_eff_max_j must be a real number in (0, {MAX_E_EFF_J:g}] J (got {e_eff_max_j!r})")
    if not (is_real(gain_max) and 1 < gain_max <= MAX_GAIN):
        raise ConfigError(f"{owner}.gain_max must be a real number in (1, {MAX_GAIN:g}] (got {gain_max!r})")


def checked_action(action: Any, owner: str):
    """``action`` as a float64 array of shape (1,); raises ``ValueError`` naming ``owner`` (e.g.
    ``"IndegoEnv.step"``) for another shape or a NaN/inf, before anything in the env changes."""
    if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":  # an agent's usual
        if not math.isfinite(action[0]):
            raise ValueError(f"{owner}: action contains NaN or inf ({action!r})")
        return action.astype(np.float64)
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}: action must be an array of one real number (got {action!r})") from exc
    # strings, complex numbers, objects and bools would convert silently or fail deep in the step
    if raw.dtype.kind not in "fiu" or raw.shape not in ((1,), ()):
        raise ValueError(f"{owner}: action must be one real number of shape (1,) "
                         f"(got dtype {raw.dtype}, shape {raw.shape})")
    a = raw.astype(np.float64).reshape(1)
    if not math.isfinite(a[0]):  # one number: math beats a numpy reduction 10 times a second
        raise ValueError(f"{owner}: action contains NaN or inf ({action!r})")
    return a


def distinct_ints(text: str, low: int, high: int, what: str) -> list[int]:
    """``"a,b,…"`` as distinct whole numbers in [``low``, ``high``], in the order given; a ValueError
    naming ``what`` and the text otherwise (a typed list a user can mistype: budgets, seeds)."""
    try:
        values = [int(v) for v in str(text).split(",")]
    except ValueError as exc:
        raise ValueError(f"{what} must be whole numbers separated by commas (got {text!r})") from exc
    if not values or any(not low <= v <= high for v in values) or len(set(values)) != len(values):
        raise ValueError(f"{what} must be distinct, each in [{low}, {high}] (got {text!r})")
    return values
