"""Compose the scene: world + human + Indego, coupled by compliant cuffs (``dm_control.mjcf``).

Cuffs are explicit spring-dampers with physical units: a zero-rest-length spatial tendon between a
site on the exo link and the coincident site on the limb, with tendon stiffness (N/m) and damping
(N·s/m). Its force is ``−k·d − c·ḋ`` along the line between the sites — an isotropic linear spring
in the sagittal plane — and it is exactly zero when exo and limb are aligned. (MuJoCo's weld/connect
equalities are soft in acceleration units, not N/m, so they are not used.)

Modes:
* ``treadmill`` (default): the pelvis has sagittal DOFs (fore-aft, vertical, pitch) held by harness
  springs that carry a set fraction of body weight at standing height, the exo's hip module has the
  same DOFs coupled to the pelvis by the belt cuffs, and the feet meet a treadmill belt. A trial
  cannot fall: the harness bounds the pelvis whatever the legs do.
* ``suspended``: pelvis and hip module fixed in the air, legs swing free; no contacts.

The only contacts are the feet's heel and toe spheres on the belt. The scene declares them as explicit
contact pairs with the parameters MuJoCo would mix from the two geoms, and takes those geoms out of
the broad phase, which then has nothing to test (``mj_collision`` costs less; the same contacts in
the same order, so the same trajectory bit for bit — tests/test_model.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

from dm_control import mjcf

from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.model.exo import load_indego
from exo_hri_bench.model.human import SIDES, build_human
from exo_hri_bench.validation import ConfigError, bounded, check_bounds, require_choice

MODES = ("treadmill", "suspended")
INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")
#: Cuff names: (exo site, human site).
CUFF_SITES = {
    "left_thigh": ("left_thigh_cuff", "left_thigh_cuff"),
    "left_shank": ("left_shank_cuff", "left_shank_cuff"),
    "right_thigh": ("right_thigh_cuff", "right_thigh_cuff"),
    "right_shank": ("right_shank_cuff", "right_shank_cuff"),
    "belt_upper": ("belt_upper", "belt_upper"),
    "belt_lower": ("belt_lower", "belt_lower"),
    "left_foot": ("left_foot_cuff", "left_foot_cuff"),
    "right_foot": ("right_foot_cuff", "right_foot_cuff"),
}
LIMB_CUFFS = ("left_thigh", "left_shank", "right_thigh", "right_shank")
FOOT_CUFFS = ("left_foot", "right_foot")
BELT_CUFFS = ("belt_upper", "belt_lower")
GRAVITY = 9.81
SUSPENDED_CLEARANCE_M = 0.25


@dataclass(frozen=True)
class SceneConfig:
    """The simulated set-up. Cuff values: published exo–leg couplings use 1500 N/m (damping 10; an open
    exo-on-leg MuJoCo model) and 1e4 N/m (a musculoskeletal exo study's bushings); 3000 N/m with
    30 N·s/m (damping ratio ≈ 0.25 on a shank link) is this project's **assumption**, as are the harness
    values."""

    user: UserConfig = field(default_factory=UserConfig)
    mode: str = "treadmill"
    #: Limb cuffs (thigh, shank): stiffness (N/m) and damping (N·s/m).
    #: Stiffness bounds: from barely holding a leg (10 N/m) to twice the stiffest published cuff model
    #: (1e4 N/m), which keeps the spring explicit-stable at the 5 ms step on a ≈ 1 kg link.
    cuff_stiffness: float = bounded(3000.0, 10.0, 2e4, "N/m")
    cuff_damping: float = bounded(30.0, 0.0, 1e3, "N·s/m")
    #: Pelvis belt (two points, which also resist relative pitch).
    belt_stiffness: float = bounded(5000.0, 10.0, 2e4, "N/m")
    belt_damping: float = bounded(100.0, 0.0, 1e3, "N·s/m")
    #: Fraction of the total (human + exo) weight the harness carries at standing height.
    body_weight_support: float = bounded(0.6, 0.0, 1.0)
    harness_stiffness_x: float = bounded(2000.0, 1.0, 1e5, "N/m")
    harness_stiffness_z: float = bounded(10000.0, 1.0, 1e5, "N/m")
    harness_stiffness_pitch: float = bounded(2000.0, 1.0, 1e5, "N·m/rad")
    harness_damping_x: float = bounded(300.0, 0.0, 1e4, "N·s/m")
    harness_damping_z: float = bounded(600.0, 0.0, 1e4, "N·s/m")
    harness_damping_pitch: float = bounded(200.0, 0.0, 1e4, "N·m·s/rad")
    #: Add the passive ankle-foot orthosis (exo.py) strapped to each foot by a cuff.
    afo: bool = False
    #: Physics step (s). 5 ms is stable for every element (random muscle and motor commands give no
    #: MuJoCo warning; contacts keep solref 0.02 s ≥ 2 steps; activation τ 10 ms ≥ 2 steps) and
    #: keeps raw physics fast; see docs/performance.md.
    timestep: float = bounded(0.005, 1e-4, 0.01, "s")
    #: MuJoCo integrator. Semi-implicit Euler (joint damping implicit) is the default: against a 10×
    #: finer reference it tracks the nominal gait more closely than implicitfast at 5 ms (whose
    #: implicit actuator and tendon damping add numerical dissipation) and is ~25 % cheaper; measure
    #: with ``exo-hri-bench bench integrator``.
    integrator: str = "Euler"

    def __post_init__(self) -> None:
        require_choice(self, "mode", MODES)
        require_choice(self, "integrator", INTEGRATORS)
        if not isinstance(self.user, UserConfig):
            raise ConfigError("SceneConfig.user must be a UserConfig")
        if not isinstance(self.afo, bool):
            raise ConfigError(f"SceneConfig.afo must be true or false (got {self.afo!r})")
        check_bounds(self)


def _world() -> mjcf.RootElement:
    with resources.as_file(resources.files("exo_hri_bench.assets").joinpath("mjcf", "world.xml")) as path:
        return mjcf.from_path(str(path))


def _add_root_dofs(frame, cfg: SceneConfig | None, spring_ref_z: float = 0.0) -> None:
    """Sagittal root DOFs on an attachment frame; harness springs when ``cfg`` is given."""
    specs = (("x", "slide", [1, 0, 0]), ("z", "slide", [0, 0, 1]), ("pitch", "hinge", [0, -1, 0]))
    for axis_name, jtype, axis in specs:
        kwargs = {}
        if cfg is not None:
            k = getattr(cfg, f"harness_stiffness_{axis_name}")
            c = getattr(cfg, f"harness_damping_{axis_name}")
            kwargs = dict(stiffness=k, damping=c, springref=spring_ref_z if axis_name == "z" else 0.0)
        # dm_control names a frame's joint "<model>/<name>/": "human/root_x/", "indego/root_x/".
        frame.add("joint", name=f"root_{axis_name}", type=jtype, axis=axis, **kwargs)


def _explicit_foot_contacts(world: mjcf.RootElement) -> None:
    """The belt's contacts with the colliding (foot) geoms as ``<pair>`` elements, in the broad phase's
    order (geom id), with the parameters MuJoCo mixes for two geoms: the larger condim and the
    larger friction per component (a pair's five: slide twice, torsion, rolling twice). Both geoms'
    solref/solimp/margin (and adhesion, solmix where the MuJoCo release has them) are MuJoCo's defaults,
    which are also a pair's: refused otherwise."""
    belt = world.find("geom", "belt")
    feet = [g for g in world.find_all("geom") if g is not belt and (g.contype or g.conaffinity)]
    for g in (belt, *feet):
        # Releases differ in which of these a geom has (4.1 dropped solmix): check those the schema knows.
        for attr in ("solref", "solimp", "solmix", "adhesion", "margin", "gap", "priority"):
            if attr in g.spec.attributes and getattr(g, attr) is not None:
                raise ConfigError(f"explicit contact pairs assume default {attr} (geom {g.full_identifier!r})")
        g.contype, g.conaffinity = 0, 0
    for foot in feet:
        f = [max(a, b) for a, b in zip(belt.friction, foot.friction, strict=True)]
        world.contact.add("pair", geom1=belt, geom2=foot, condim=max(belt.condim or 3, foot.condim or 3),
                          friction=[f[0], f[0], f[1], f[2], f[2]])


def build_scene(cfg: SceneConfig | None = None, explicit_contacts: bool = True) -> mjcf.RootElement:
    """The composed ``mjcf`` model for ``cfg`` (compile it with :func:`make_physics`);
    ``explicit_contacts=False`` leaves the foot contacts to MuJoCo's broad phase (the same physics)."""
    cfg = cfg or SceneConfig()
    user = cfg.user
    world = _world()
    world.option.timestep = cfg.timestep
    world.option.integrator = cfg.integrator
    human = build_human(user)
    exo = load_indego(user, afo=cfg.afo)
    if cfg.mode == "treadmill":
        hip_z = user.hip_height_m
    else:
        hip_z = user.hip_height_m + SUSPENDED_CLEARANCE_M
        world.find("body", "treadmill").remove()
        world.find("actuator", "belt").remove()
    human_frame = world.attach(human)
    human_frame.pos = [0, 0, hip_z]
    exo_frame = world.attach(exo)
    exo_frame.pos = [0, 0, hip_z]
    if cfg.mode == "treadmill":
        total_weight = (user.mass_kg + sum(b.inertial.mass for b in exo.find_all("body"))) * GRAVITY
        _add_root_dofs(human_frame, cfg, spring_ref_z=cfg.body_weight_support * total_weight /
                       cfg.harness_stiffness_z)
        _add_root_dofs(exo_frame, None)
        if explicit_contacts:
            _explicit_foot_contacts(world)

    cuffs = LIMB_CUFFS + (BELT_CUFFS if cfg.mode == "treadmill" else ()) + (FOOT_CUFFS if cfg.afo else ())
    for name in cuffs:
        exo_site, human_site = CUFF_SITES[name]
        belt = name in BELT_CUFFS
        tendon = world.tendon.add(
            "spatial", name=f"cuff_{name}", stiffness=cfg.belt_stiffness if belt else cfg.cuff_stiffness,
            damping=cfg.belt_damping if belt else cfg.cuff_damping, springlength=[0.0, 0.0],
            width=0.006, rgba=[0.1, 0.6, 0.9, 1],
        )
        tendon.add("site", site=exo.find("site", exo_site))
        tendon.add("site", site=human.find("site", human_site))
    return world


__all__ = ["SIDES", "SceneConfig", "build_scene", "MODES", "INTEGRATORS"]
