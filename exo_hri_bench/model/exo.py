"""The Indego exoskeleton (``assets/mjcf/indego.xml``), fitted to a user within its adjustment range.

Facts (the FDA 510(k) summary K152416; Parker et al.): five modules, powered sagittal hips and knees,
≈ 12 kg (26 lb). Every other
number here is an **assumption** (no public Indego model exists), kept in this one place:
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

from dm_control import mjcf

from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.validation import ConfigError

EXO_SIDES = ("left", "right")
EXO_JOINTS = ("hip", "knee")
#: Motor peak torque (N·m); no public source gives it: an **assumption** of the order of 40–60 N·m.
MOTOR_TORQUE_LIMIT_NM = 50.0
#: Segment masses (kg): **assumed** 2.5 kg thighs and 1.2 kg shanks (no public source); the hip module
#: (battery, processor) takes the rest of the 26 lb ≈ 11.8 kg total.
HIP_MODULE_MASS_KG = 4.4
#: Thigh and shank link-length adjustment ranges (m): those of users of about 1.55–1.91 m with de
#: Leva's ratios (assumption; Indego fits a range of statures, the exact one is not public).
THIGH_RANGE_M = (0.375, 0.465)
SHANK_RANGE_M = (0.385, 0.478)
#: Fraction of the link length at which each cuff sits (assumption).
THIGH_CUFF_FRACTION = 0.5
SHANK_CUFF_FRACTION = 0.4
#: Link centre of mass as a fraction of its length (assumption).
LINK_COM_FRACTION = 0.4
#: Optional passive ankle-foot orthosis (Indego is used with a carbon-fibre AFO, Parker et al.):
#: mass per side (kg), ankle stiffness (N·m/rad) and damping (N·m·s/rad). Assumptions.
AFO_MASS_KG = 0.35
AFO_STIFFNESS = 8.0
AFO_DAMPING = 0.3


@dataclass(frozen=True)
class ExoFit:
    thigh_m: float
    shank_m: float


def fit_to_user(user: UserConfig) -> ExoFit:
    """The exo link lengths for ``user``; refuses a user outside the device's adjustment range."""
    thigh, shank = user.segment("thigh").length, user.segment("shank").length
    for name, value, (lo, hi) in (("thigh", thigh, THIGH_RANGE_M), ("shank", shank, SHANK_RANGE_M)):
        if not lo <= value <= hi:
            raise ConfigError(
                f"UserConfig.height_m={user.height_m}: the user's {name} ({value:.3f} m) is outside the "
                f"Indego's {name} adjustment range [{lo}, {hi}] m"
            )
    return ExoFit(thigh, shank)


def load_indego(user: UserConfig, afo: bool = False) -> mjcf.RootElement:
    """Load ``indego.xml`` and adjust link lengths, masses and cuff sites to ``user``; with ``afo`` add a
    passive ankle-foot orthosis (a sprung ankle hinge and a foot plate strapped to the foot) per side."""
    fit = fit_to_user(user)
    with resources.as_file(resources.files("exo_hri_bench.assets").joinpath("mjcf", "indego.xml")) as path:
        exo = mjcf.from_path(str(path))
    hip = exo.find("body", "hip_module")
    hip.inertial.mass = HIP_MODULE_MASS_KG
    for side in EXO_SIDES:
        thigh, shank = exo.find("body", f"{side}_thigh"), exo.find("body", f"{side}_shank")
        y_exo = float(thigh.pos[1])
        y_leg = (1.0 if side == "left" else -1.0) * user.hip_half_width_m
        for body, length, cuff_frac in ((thigh, fit.thigh_m, THIGH_CUFF_FRACTION),
                                        (shank, fit.shank_m, SHANK_CUFF_FRACTION)):
            geom = body.find("geom", body.name)
            geom.fromto = [0, 0, 0, 0, 0, -length]
            m = float(body.inertial.mass)
            body.inertial.pos = [0, 0, -LINK_COM_FRACTION * length]
            i_rod = m * length**2 / 12.0
            body.inertial.diaginertia = [i_rod, i_rod, 0.5 * m * 0.03**2]
            # The cuff sits on the user's leg (its y), at the same point of the limb, so exo and limb
            # aligned at rest means a zero-length, force-free cuff.
            body.find("site", f"{side}_{body.name.split('_')[1]}_cuff").pos = [0, y_leg - y_exo, -cuff_frac * length]
        shank.pos = [0, 0, -fit.thigh_m]
        if afo:
            _add_afo(shank, side, fit, user, y_leg - y_exo)
    return exo


def _add_afo(shank, side: str, fit: ExoFit, user: UserConfig, dy: float) -> None:
    foot_len = user.segment("foot").length
    plate = shank.add("body", name=f"{side}_afo", pos=[0, 0, -fit.shank_m])
    plate.add("joint", name=f"{side}_afo_ankle", type="hinge", axis=[0, -1, 0], range=[-0.6, 0.4],
              stiffness=AFO_STIFFNESS, damping=AFO_DAMPING, armature=0.002)
    plate.add("inertial", pos=[0.25 * foot_len, dy, -0.5 * user.ankle_height_m], mass=AFO_MASS_KG,
              diaginertia=[2e-4, 1.5e-3, 1.5e-3])
    plate.add("geom", name=f"{side}_afo", type="box", size=[0.45 * foot_len, 0.05, 0.004],
              pos=[0.3 * foot_len, dy, -user.ankle_height_m - 0.006])
    plate.add("site", name=f"{side}_foot_cuff", pos=[0.3 * foot_len, dy, -0.5 * user.ankle_height_m])


def exo_mass(exo: mjcf.RootElement) -> float:
    return float(sum(b.inertial.mass for b in exo.find_all("body") if b.inertial is not None))

