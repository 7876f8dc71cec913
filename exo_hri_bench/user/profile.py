"""Who wears the exo: a typed user profile, and cohorts drawn from documented distributions.

A :class:`UserProfile` is everything the simulated user is: their body (anthropometry and muscle
strength, :class:`~exo_hri_bench.model.anthropometry.UserConfig`), how hard they push, how fast they
react, how much cadence error they accept, when they act, and whether they tire. The hidden desired
gait is *not* part of the profile: it is the task's schedule.

A :class:`UserDistribution` draws profiles from per-field distributions written as data (``tasks/``):
a number (fixed), ``{"uniform": [a, b]}``, ``{"normal": [mean, sd], "clip": [lo, hi]}``,
``{"lognormal": [median, sigma], "clip": [lo, hi]}`` or ``{"choice": [...], "p": [...]}``. Every draw
comes from the generator it is given, in a fixed field order, so a seed fixes the cohort.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_hri_bench.model.anthropometry import MASS_RANGE_KG, MUSCLE_GROUPS, SEXES, GroupStrength, UserConfig
from exo_hri_bench.user.fatigue import FatigueConfig
from exo_hri_bench.user.interacting import InteractionConfig
from exo_hri_bench.validation import ConfigError, field_bounds, from_dict, is_real, replace_checked


@dataclass(frozen=True)
class UserProfile(InteractionConfig):
    """A simulated user: how they interact (every field of
    :class:`~exo_hri_bench.user.interacting.InteractionConfig`: effort, band, reaction delay, pulse timing,
    redundancy-solve settings, optional fatigue) and their ``body``. A profile *is* the
    :class:`~exo_hri_bench.user.interacting.InteractingUser`'s configuration. Values other than the body's are
    **assumptions** (no public source gives a person's interaction pulses); the paper's user pushes
    in pulses (Sec. IV-A), hence the timing."""

    body: UserConfig = field(default_factory=UserConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.body, UserConfig):
            raise ConfigError("UserProfile.body must be a UserConfig")
        super().__post_init__()

    def replace(self, **changes: Any) -> UserProfile:
        return replace_checked(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "UserProfile") -> UserProfile:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: expected a mapping, got {type(data).__name__}")
        d = dict(data)
        if "body" in d:
            d["body"] = UserConfig.from_dict(d["body"], source=f"{source} body")
        if d.get("fatigue") is not None:
            d["fatigue"] = from_dict(FatigueConfig, d["fatigue"], source=f"{source} fatigue")
        return from_dict(cls, d, source=source)


# --------------------------------------------------------------------------------- distributions
_BODY_FIELDS = ("height_m", "bmi", "sex", "strength")
_PROFILE_FIELDS = ("effort_nm", "reaction_delay_s", "band_rad_s")


def _field_range(name: str) -> tuple[float, float]:
    """The range a drawn value must land in: the field's declared bounds (BMI: any the mass clip
    keeps, see UserDistribution)."""
    if name == "bmi":
        return (5.0, 80.0)
    if name in MUSCLE_GROUPS:
        b = field_bounds(GroupStrength, name)
    elif name in _BODY_FIELDS:
        b = field_bounds(UserConfig, name)
    else:
        b = field_bounds(InteractionConfig, name)
    # draws are rounded to 4 decimals: an open lower bound needs a margin the rounding cannot cross
    return (b.low + 1e-3 if b.low_open else b.low), b.high


def _numbers(x: Any, n: int) -> bool:
    return isinstance(x, list) and len(x) == n and all(is_real(a) and math.isfinite(a) for a in x)


def _check_spec(name: str, spec: Any, source: str) -> None:
    """A field's distribution is well formed and every value it can draw is valid for the field, so a
    cohort that loads can always be sampled."""
    where = f"{source}: field {name!r}"
    if name == "sex":
        choices = spec.get("choice") if isinstance(spec, Mapping) else [spec]
        if isinstance(spec, Mapping) and (set(spec) - {"choice", "p"}):
            raise ConfigError(f"{where} must be a sex or {{'choice': [...], 'p': [...]}} (got keys {sorted(spec)})")
        if not (isinstance(choices, list) and choices and all(isinstance(c, str) and c in SEXES for c in choices)):
            raise ConfigError(f"{where} must draw from {SEXES} (got {spec!r})")
        _check_p(spec, len(choices), where)
        return
    lo, hi = _field_range(name)
    if not isinstance(spec, Mapping):
        if not (is_real(spec) and lo <= spec <= hi):
            raise ConfigError(f"{where} must be a real number in [{lo:g}, {hi:g}] or a distribution (got {spec!r})")
        return
    kinds = [k for k in ("uniform", "normal", "lognormal", "choice") if k in spec]
    extra = sorted(set(spec) - {"uniform", "normal", "lognormal", "choice", "clip", "p"})
    if len(kinds) != 1 or extra:
        raise ConfigError(f"{where} needs exactly one of uniform/normal/lognormal/choice (got keys {sorted(spec)})")
    kind = kinds[0]
    args = spec[kind]
    if kind == "choice":
        if not (isinstance(args, list) and 1 <= len(args) <= 1000 and all(is_real(a) for a in args)):
            raise ConfigError(f"{where}: choice needs a list of 1 to 1000 real numbers (got {args!r})")
        _check_p(spec, len(args), where)
        support = (min(args), max(args))
    else:
        if not _numbers(args, 2):
            raise ConfigError(f"{where}: {kind} needs two finite real numbers (got {args!r})")
        if kind == "uniform" and not args[0] <= args[1]:
            raise ConfigError(f"{where}: uniform needs low <= high (got {args})")
        if kind in ("normal", "lognormal") and args[1] < 0:
            raise ConfigError(f"{where}: {kind} needs a non-negative spread (got {args[1]})")
        if kind == "lognormal" and args[0] <= 0:
            raise ConfigError(f"{where}: lognormal needs a positive median (got {args[0]})")
        support = tuple(args) if kind == "uniform" else (-math.inf, math.inf)
    clip = spec.get("clip")
    if clip is not None:
        if not (_numbers(clip, 2) and clip[0] <= clip[1]):
            raise ConfigError(f"{where}: clip must be [low, high] with low <= high (got {clip!r})")
        support = (max(support[0], clip[0]), min(support[1], clip[1]))
    if not lo <= support[0] <= support[1] <= hi:
        raise ConfigError(f"{where}: can draw values in [{support[0]:g}, {support[1]:g}], outside the field's "
                          f"[{lo:g}, {hi:g}] (clip it)")


def _check_p(spec: Any, n: int, where: str) -> None:
    p = spec.get("p") if isinstance(spec, Mapping) else None
    if p is not None and not (_numbers(p, n) and abs(sum(p) - 1.0) <= 1e-9 and min(p) >= 0):
        raise ConfigError(f"{where}: p must be {n} non-negative numbers summing to 1 (got {p!r})")


def _draw(spec: Any, rng: np.random.Generator) -> Any:
    if not isinstance(spec, Mapping):
        return spec
    if "choice" in spec:
        return spec["choice"][int(rng.choice(len(spec["choice"]), p=spec.get("p")))]
    if "uniform" in spec:
        x = rng.uniform(*spec["uniform"])
    elif "normal" in spec:
        x = rng.normal(*spec["normal"])
    else:
        median, sigma = spec["lognormal"]
        x = median * math.exp(sigma * rng.standard_normal())
    if "clip" in spec:
        x = min(max(x, spec["clip"][0]), spec["clip"][1])
    return float(x)


@dataclass(frozen=True)
class UserDistribution:
    """Per-field distributions of a cohort. Body mass is drawn through the body-mass index
    (mass = BMI × height², kept within the model's 35–150 kg); per-group strength factors multiply the
    global strength. Fields not listed keep :class:`UserProfile`'s defaults (``base``)."""

    fields: Mapping[str, Any]
    groups: Mapping[str, Any] = field(default_factory=dict)
    base: UserProfile = field(default_factory=UserProfile)

    def __post_init__(self) -> None:
        src = "UserDistribution"
        unknown = sorted(set(self.fields) - set(_BODY_FIELDS + _PROFILE_FIELDS))
        if unknown:
            raise ConfigError(f"{src}: unknown field(s) {unknown}; valid: {sorted(_BODY_FIELDS + _PROFILE_FIELDS)}")
        bad_groups = sorted(set(self.groups) - set(MUSCLE_GROUPS))
        if bad_groups:
            raise ConfigError(f"{src}: unknown muscle group(s) {bad_groups}; valid: {list(MUSCLE_GROUPS)}")
        for name, spec in {**self.fields, **self.groups}.items():
            _check_spec(name, spec, src)

    def sample(self, rng: np.random.Generator) -> UserProfile:
        """One user; the draws follow a fixed field order so the same generator state gives the same user."""
        f, b = self.fields, self.base.body
        height = float(_draw(f.get("height_m", b.height_m), rng))
        bmi = _draw(f.get("bmi", b.mass_kg / b.height_m**2), rng)
        sex = _draw(f.get("sex", b.sex), rng)
        strength = float(_draw(f.get("strength", b.strength), rng))
        groups = GroupStrength(**{g: float(_draw(self.groups[g], rng)) for g in MUSCLE_GROUPS if g in self.groups})
        mass = min(max(float(bmi) * height**2, MASS_RANGE_KG[0]), MASS_RANGE_KG[1])
        body = UserConfig(height_m=round(height, 4), mass_kg=round(mass, 2), sex=sex,
                          strength=round(strength, 4), groups=groups)
        extra = {k: round(float(_draw(f[k], rng)), 4) for k in _PROFILE_FIELDS if k in f}
        return self.base.replace(body=body, **extra)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "users") -> UserDistribution:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: expected a mapping")
        d = dict(data)
        base = UserProfile.from_dict(d.pop("base", {}), source=f"{source} base")
        groups = d.pop("groups", {})
        try:
            return cls(fields=d, groups=groups, base=base)
        except ConfigError as exc:
            raise ConfigError(str(exc).replace("UserDistribution", source, 1)) from exc
