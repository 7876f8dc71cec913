"""Parameterized users: anthropometry (de Leva 1996) and muscle strength, as a validated config.

Segment fractions are from de Leva (1996), adjusted Zatsiorsky–Seluyanov parameters. de Leva gives
segment-length-to-stature ratios for males only in that table; the same ratios are used for females
(**assumption**), while masses, centres of mass and radii of gyration use the sex-specific values.
The pelvis carries the rest of the body (head, arms, trunk): the human's total mass is exactly M.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from exo_hri_bench.validation import ConfigError, bounded, check_bounds, from_dict, replace_checked, require_choice

SEXES = ("male", "female")

# de Leva (1996): mass/M, COM/L (from proximal joint), r_g sagittal / transverse / longitudinal (per L).
_DE_LEVA = {
    "male": {
        "thigh": (0.1416, 0.4095, 0.329, 0.329, 0.149),
        "shank": (0.0433, 0.4459, 0.255, 0.249, 0.103),
        "foot": (0.0137, 0.4415, 0.257, 0.245, 0.124),
    },
    "female": {
        "thigh": (0.1478, 0.3612, 0.369, 0.364, 0.162),
        "shank": (0.0481, 0.4416, 0.271, 0.267, 0.093),
        "foot": (0.0129, 0.4014, 0.299, 0.279, 0.139),
    },
}
# de Leva (1996): segment length / stature (male).
_LENGTH_RATIO = {"thigh": 0.2425, "shank": 0.2493, "foot": 0.1482}
#: Height of the ankle joint above the sole, as a fraction of stature. Assumption (≈ 0.039 H, Winter).
ANKLE_HEIGHT_RATIO = 0.039
#: Heel-to-ankle horizontal distance as a fraction of foot length. Assumption.
HEEL_FRACTION = 0.2
#: Half distance between the hip joint centres as a fraction of stature. Assumption (≈ 0.05 H).
HIP_HALF_WIDTH_RATIO = 0.05

#: Muscle groups whose strength can be set on their own (see :mod:`exo_hri_bench.model.muscles`).
MUSCLE_GROUPS = (
    "hip_flexors",
    "hip_extensors",
    "knee_flexors",
    "knee_extensors",
    "ankle_plantarflexors",
    "ankle_dorsiflexors",
)


#: Strength factors (× a healthy adult's muscle forces): at least 0.5 % (weaker is a paralysed muscle,
#: for which the muscle model's redundancy solve is not defined: a factor near 0 ran until the physics
#: diverged) and at most 3, beyond the strongest athletes' ≈ 2×. A group's effective strength (global ×
#: group factor) must lie in the same range.
STRENGTH_RANGE = (0.005, 3.0)
#: Statures the Indego fits (m): its thigh and shank links adjust over THIGH_RANGE_M and
#: SHANK_RANGE_M (model/exo.py), which de Leva's length ratios map to 1.546–1.917 m; a test checks
#: that both ends fit. Heights outside it would pass here and fail when the exo is fitted.
HEIGHT_RANGE_M = (1.55, 1.91)
#: Body masses (kg) the model is built for.
MASS_RANGE_KG = (35.0, 150.0)


@dataclass(frozen=True)
class GroupStrength:
    """Strength factor per muscle group, multiplying the global factor (1 = healthy adult)."""

    hip_flexors: float = bounded(1.0, *STRENGTH_RANGE)
    hip_extensors: float = bounded(1.0, *STRENGTH_RANGE)
    knee_flexors: float = bounded(1.0, *STRENGTH_RANGE)
    knee_extensors: float = bounded(1.0, *STRENGTH_RANGE)
    ankle_plantarflexors: float = bounded(1.0, *STRENGTH_RANGE)
    ankle_dorsiflexors: float = bounded(1.0, *STRENGTH_RANGE)

    def __post_init__(self) -> None:
        check_bounds(self)

    def factor(self, group: str) -> float:
        if group not in MUSCLE_GROUPS:
            raise ConfigError(f"unknown muscle group {group!r}; valid: {list(MUSCLE_GROUPS)}")
        return float(getattr(self, group))


@dataclass(frozen=True)
class Segment:
    """One rigid segment: length (m), mass (kg), COM distance from the proximal joint (m), and the
    principal moments of inertia about the COM (kg·m²) in the order sagittal (y), transverse (x),
    longitudinal (along the segment)."""

    length: float
    mass: float
    com: float
    inertia_sagittal: float
    inertia_transverse: float
    inertia_longitudinal: float


@dataclass(frozen=True)
class UserConfig:
    """A simulated user's body: a stature the Indego fits (:data:`HEIGHT_RANGE_M`), a mass in
    :data:`MASS_RANGE_KG`, strength factors in :data:`STRENGTH_RANGE`."""

    height_m: float = bounded(1.75, *HEIGHT_RANGE_M, "m")
    mass_kg: float = bounded(75.0, *MASS_RANGE_KG, "kg")
    sex: str = "male"
    #: Global strength factor on every muscle's active (maximum isometric) force.
    strength: float = bounded(1.0, *STRENGTH_RANGE)
    #: Per-group factors, multiplied with ``strength``.
    groups: GroupStrength = field(default_factory=GroupStrength)

    def __post_init__(self) -> None:
        check_bounds(self)
        require_choice(self, "sex", SEXES)
        if not isinstance(self.groups, GroupStrength):
            raise ConfigError("UserConfig.groups must be a GroupStrength")
        lo, hi = STRENGTH_RANGE
        for group in MUSCLE_GROUPS:
            if not lo <= self.muscle_strength(group) <= hi:
                raise ConfigError(f"UserConfig: strength × groups.{group} = {self.muscle_strength(group):.3g} must "
                                  f"lie in [{lo}, {hi}] (a group's effective strength)")

    @classmethod
    def from_dict(cls, data: dict, source: str = "") -> UserConfig:
        """Build from a mapping (``groups`` a nested mapping); errors name ``source`` and the field."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source or cls.__name__}: expected a mapping, got {type(data).__name__}")
        d = dict(data)
        if "groups" in d and not isinstance(d["groups"], GroupStrength):
            d["groups"] = from_dict(GroupStrength, d["groups"], source=f"{source or 'UserConfig'}.groups")
        return from_dict(cls, d, source=source)

    def replace(self, **changes) -> UserConfig:
        """A copy with ``changes`` applied (validated)."""
        return replace_checked(self, **changes)

    def muscle_strength(self, group: str) -> float:
        return self.strength * self.groups.factor(group)

    def segment(self, name: str) -> Segment:
        """de Leva segment ``thigh``, ``shank`` or ``foot`` for this user."""
        mass_frac, com_frac, rg_sag, rg_trans, rg_long = _DE_LEVA[self.sex][name]
        length = _LENGTH_RATIO[name] * self.height_m
        mass = mass_frac * self.mass_kg
        return Segment(
            length=length,
            mass=mass,
            com=com_frac * length,
            inertia_sagittal=mass * (rg_sag * length) ** 2,
            inertia_transverse=mass * (rg_trans * length) ** 2,
            inertia_longitudinal=mass * (rg_long * length) ** 2,
        )

    @property
    def pelvis_mass_kg(self) -> float:
        """Head, arms, trunk and pelvis: M minus both legs."""
        legs = sum(self.segment(s).mass for s in ("thigh", "shank", "foot"))
        return self.mass_kg - 2.0 * legs

    @property
    def ankle_height_m(self) -> float:
        return ANKLE_HEIGHT_RATIO * self.height_m

    @property
    def hip_height_m(self) -> float:
        """Hip joint centre above the floor when standing straight."""
        return self.segment("thigh").length + self.segment("shank").length + self.ankle_height_m

    @property
    def hip_half_width_m(self) -> float:
        return HIP_HALF_WIDTH_RATIO * self.height_m
