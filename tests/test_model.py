"""The physics model: scene composition, anthropometry, muscles, cuffs, stability, rendering."""

import dataclasses
import itertools
import math

import mujoco
import numpy as np
import pytest

from exo_hri_bench.model.anthropometry import HEIGHT_RANGE_M, GroupStrength, UserConfig
from exo_hri_bench.model.exo import fit_to_user
from exo_hri_bench.model.human import JOINT_PROPERTIES
from exo_hri_bench.model.muscles import MUSCLES, REFERENCE_STATURE_M
from exo_hri_bench.model.physics import HUMAN_JOINT_ORDER, make_physics
from exo_hri_bench.model.scene import SceneConfig, build_scene
from exo_hri_bench.model.strength import max_isometric_torques
from exo_hri_bench.validation import ConfigError


@pytest.fixture(scope="module")
def treadmill():
    return make_physics(SceneConfig())


@pytest.fixture(scope="module")
def suspended():
    return make_physics(SceneConfig(mode="suspended"))


@pytest.mark.parametrize(
    ("height", "mass", "sex", "strength"),
    list(itertools.product((1.56, 1.9), (45.0, 130.0), ("male", "female"), (0.25, 1.5))),
)
@pytest.mark.slow
def test_scene_compiles_over_a_grid_of_users(height, mass, sex, strength):
    physics = make_physics(SceneConfig(user=UserConfig(height_m=height, mass_kg=mass, sex=sex, strength=strength)))
    physics.forward()
    assert np.all(np.isfinite(physics.data.qpos))
    assert all(abs(physics.cuff_tension(n)) < 1e-9 for n in physics.cuff_names)


def test_object_counts_are_pinned(treadmill, suspended):
    m = treadmill.model
    assert (m.nq, m.nv, m.nu, m.na, m.ntendon, m.nbody) == (17, 17, 23, 18, 24, 16)
    # Muscle paths through sites only (12 two-point and 6 three-point paths, 6 two-point cuffs): no
    # wrapping geoms.
    assert (m.nsite, m.ngeom, m.ptr.nwrap) == (56, 19, 54)
    assert set(m.ptr.wrap_type) == {int(mujoco.mjtWrap.mjWRAP_SITE)}
    assert m.npair == 4 and treadmill.model.ptr.geom_contype.sum() == 0  # the feet's explicit contact pairs
    assert len(treadmill.muscle_names) == 18 and len(treadmill.cuff_names) == 6
    s = suspended.model
    assert (s.nq, s.nv, s.nu, s.na, s.ntendon, s.nbody) == (10, 10, 22, 18, 22, 15)
    assert s.npair == 0


def test_explicit_foot_contacts_are_the_broad_phase_contacts_bit_for_bit():
    """The scene's four foot–belt <pair>s against the same geoms left to MuJoCo's broad phase: the
    same contacts, in the same order, with the same parameters, so the same trajectory exactly
    (a walk with random muscle commands: heel strikes, double support, a foot in the air)."""
    from exo_hri_bench.model.physics import ExoHRIPhysics
    from exo_hri_bench.perf.nominal_gait import NominalGait

    runs = []
    for explicit in (True, False):
        root = build_scene(SceneConfig(), explicit_contacts=explicit)
        physics = ExoHRIPhysics.from_xml_string(root.to_xml_string(), assets=root.get_assets())
        physics.scene_config = SceneConfig()
        m, d = physics.model.ptr, physics.data.ptr
        assert m.npair == (4 if explicit else 0)
        gait, rng = NominalGait(physics), np.random.default_rng(0)
        states, contacts = [], []
        for k in range(1200):
            physics.set_exo_targets(gait.next_targets())
            if k % 20 == 0:
                d.ctrl[physics.indices.muscles] = rng.uniform(0.0, 0.3, len(physics.indices.muscles))
            mujoco.mj_step(m, d)
            states.append(np.concatenate([d.qpos, d.qvel, d.act]))
            contacts.append(d.ncon)
        runs.append((np.array(states), np.array(contacts)))
    (a, ca), (b, cb) = runs
    assert set(ca) >= {1, 2} and np.array_equal(ca, cb)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("attr, value", [("solref", [0.01, 1.0]), ("margin", 0.001), ("priority", 1)])
def test_explicit_foot_contacts_refuse_a_geom_whose_contact_parameters_a_pair_would_not_mix(attr, value):
    """A <pair> takes MuJoCo's default contact parameters, not the geoms' own: a foot geom with its own
    ``attr`` would silently change the contact, so the scene builder refuses it, naming both."""
    from exo_hri_bench.model.scene import _explicit_foot_contacts

    root = build_scene(SceneConfig(), explicit_contacts=False)
    foot = next(g for g in root.find_all("geom") if g.name != "belt" and (g.contype or g.conaffinity))
    setattr(foot, attr, value)
    with pytest.raises(ConfigError, match=f"default {attr} .*{foot.name}"):
        _explicit_foot_contacts(root)


@pytest.mark.parametrize("mode", ["treadmill", "suspended"])
def test_random_commands_for_10s_give_no_warning_and_no_fall(mode):
    physics = make_physics(SceneConfig(mode=mode))
    m, d = physics.model.ptr, physics.data.ptr
    rng = np.random.default_rng(0)
    standing = physics.pelvis_height()
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    n_per = round(0.1 / m.opt.timestep)
    lowest = standing
    for _ in range(100):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d, nstep=n_per)
        lowest = min(lowest, physics.pelvis_height())
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.act))
    assert lowest > standing - 0.15  # the harness (or the fixed pelvis) keeps the user up


def test_segment_masses_match_de_leva_within_one_percent():
    # de Leva 1996, mass fractions of body mass.
    fractions = {"male": {"thigh": 0.1416, "shank": 0.0433, "foot": 0.0137},
                 "female": {"thigh": 0.1478, "shank": 0.0481, "foot": 0.0129}}
    for sex, mass in (("male", 82.0), ("female", 61.0)):
        physics = make_physics(SceneConfig(user=UserConfig(mass_kg=mass, sex=sex, height_m=1.7), mode="suspended"))
        m = physics.model
        for side, seg in itertools.product(("left", "right"), ("thigh", "shank", "foot")):
            got = m.body_mass[m.name2id(f"human/{side}_{seg}", "body")]
            assert got == pytest.approx(fractions[sex][seg] * mass, rel=0.01)
        total = sum(m.body_mass[i] for i in range(m.nbody) if m.id2name(i, "body").startswith("human/"))
        assert total == pytest.approx(mass, rel=1e-9)
        exo = sum(m.body_mass[i] for i in range(m.nbody) if m.id2name(i, "body").startswith("indego/"))
        assert 11.0 < exo < 13.5  # FDA 510(k) K152416 / Parker et al.: 26 lb ≈ 11.8–13 kg


def test_every_moment_arm_has_the_right_sign_over_the_joint_range(suspended):
    """Over a grid spanning each leg's three joint ranges, every muscle's moment arm at each joint
    it crosses keeps its anatomical sign and stays within 0.25–2.5× the published value."""
    physics = suspended
    scale = 1.75 / REFERENCE_STATURE_M
    grids = [np.linspace(*JOINT_PROPERTIES[j].range, 7) for j in ("hip", "knee", "ankle")]
    names = list(physics.muscle_names)
    for q in itertools.product(*grids):
        physics.data.qpos[physics.indices.human_qpos[:3]] = q
        physics.forward()
        arms = physics.muscle_moment_arms()
        for spec in MUSCLES:
            row = names.index(f"left_{spec.name}")
            crossed = {c.joint: c for c in spec.crossings}
            for col, joint in enumerate(("hip", "knee", "ankle")):
                a = arms[row, col]
                if joint not in crossed:
                    assert abs(a) < 1e-9, (spec.name, joint, q)
                    continue
                # flexion/dorsiflexion positive: anterior at the hip and ankle, posterior at the knee
                anatomical = crossed[joint].side * (-1 if joint == "knee" else 1)
                assert np.sign(a) == anatomical, (spec.name, joint, q, a)
                assert 0.25 <= abs(a) / (crossed[joint].moment_arm * scale) <= 2.5, (spec.name, joint, q, a)


def test_pulley_sites_give_the_published_moment_arm_mid_range_and_equal_arms_at_both_ends(suspended):
    """MuJoCo's own moment arms (not pulleys.py's planar geometry) at each crossing: the published
    value at the middle of the joint range, the same value at its two ends, smaller there."""
    physics = suspended
    scale = 1.75 / REFERENCE_STATURE_M
    names = list(physics.muscle_names)
    cols = {"hip": 0, "knee": 1, "ankle": 2}

    def arms_at(joint, q):
        physics.data.qpos[physics.indices.human_qpos[:3]] = 0.0
        physics.data.qpos[physics.indices.human_qpos[cols[joint]]] = q
        physics.forward()
        return physics.muscle_moment_arms()[:, cols[joint]]

    for spec in MUSCLES:
        row = names.index(f"left_{spec.name}")
        for crossing in spec.crossings:
            lo, hi = JOINT_PROPERTIES[crossing.joint].range
            mid = abs(arms_at(crossing.joint, 0.5 * (lo + hi))[row])
            ends = [abs(arms_at(crossing.joint, q)[row]) for q in (lo, hi)]
            assert mid == pytest.approx(crossing.moment_arm * scale, rel=1e-6), (spec.name, crossing.joint)
            assert ends[0] == pytest.approx(ends[1], rel=1e-6), (spec.name, crossing.joint)
            assert ends[0] < mid


def test_pulley_placement_is_refused_where_no_site_gives_the_arm():
    """A moment arm longer than the geometry allows (0.5 m from a far site 5 cm away) is refused with
    a message naming the arm and the range, not placed wrongly."""
    from exo_hri_bench.model.pulleys import place_pulley

    hip = (math.radians(-30.0), math.radians(90.0))
    with pytest.raises(ValueError, match=r"0\.5000 m .* -30\.\.90 deg"):
        place_pulley(np.array([0.0, -0.05]), -1.0, hip, 0.5, flexes=True)
    ok = place_pulley(np.array([0.0, -0.2]), -1.0, hip, 0.05, flexes=True)
    assert ok.arms[1] == pytest.approx(0.05, rel=1e-9) and ok.arms[0] == pytest.approx(ok.arms[2], rel=1e-9)
    assert 0.0 < ok.arms[0] < 0.05


def test_max_isometric_knee_extension_in_published_range(suspended):
    # Absolute isometric knee torques of healthy men (n = 35), range 99.3–311.5 N·m for extensors:
    # "Absolute and Normalized Normative Torque Values of Knee Extensors and Flexors in Healthy Trained
    # Subjects", Arthrosc Sports Med Rehabil 2024, doi:10.1016/j.asmr.2023.100861.
    torques = max_isometric_torques(suspended)
    assert 99.3 <= torques["knee_extension"] <= 311.5
    assert all(v > 0 for v in torques.values())


# Ankle peak torques of 200 healthy adults (dominant side, mean ± SD): dorsiflexion 47.9 ± 14.3 N·m,
# plantarflexion 136.4 ± 43.5 N·m — da Fonseca et al., "Normative values of ankle strength", World J Orthop
# 2025;16(10):108858, doi:10.5312/wjo.v16.i10.108858. The published range taken is mean ± 2 SD.
def test_max_isometric_ankle_dorsiflexion_in_published_range(suspended):
    assert 47.9 - 2 * 14.3 <= max_isometric_torques(suspended)["ankle_dorsiflexion"] <= 47.9 + 2 * 14.3


def test_max_isometric_ankle_plantarflexion_in_published_range(suspended):
    # (SOL 4000 N and GAS 1500 N at their published mid-range ankle arm, 4 cm: ≈205 N·m; at 5 cm, ≈256.)
    assert 136.4 - 2 * 43.5 <= max_isometric_torques(suspended)["ankle_plantarflexion"] <= 136.4 + 2 * 43.5


def test_max_isometric_knee_flexion_in_published_range(suspended):
    # Same source as above: men's flexors range 51.8–137.2 N·m. (The knee flexors' moment arms are
    # about half their mid-range value at full extension: pulleys.py; with constant, cylinder-held
    # arms this was ≈ 200 N·m.)
    assert 51.8 <= max_isometric_torques(suspended)["knee_flexion"] <= 137.2


def test_strength_halves_active_force_exactly():
    full = make_physics(SceneConfig(mode="suspended"))
    half = make_physics(SceneConfig(mode="suspended", user=UserConfig(strength=0.5)))
    t_full = max_isometric_torques(full, active_only=True)
    t_half = max_isometric_torques(half, active_only=True)
    for key in t_full:
        assert t_half[key] == pytest.approx(0.5 * t_full[key], rel=1e-9)
    # Passive force does not scale: at zero activation both pull the same.
    for ph in (full, half):
        ph.data.act[:] = 0.0
        ph.data.qpos[ph.indices.human_qpos[1]] = 1.8  # deep knee flexion stretches the quadriceps
        ph.forward()
    assert np.allclose(full.muscle_forces(), half.muscle_forces())
    assert np.min(full.muscle_forces()) < -1.0
    # A per-group factor scales only that group's muscles.
    weak_df = make_physics(SceneConfig(mode="suspended",
                                       user=UserConfig(groups=GroupStrength(ankle_dorsiflexors=0.5))))
    t = max_isometric_torques(weak_df, active_only=True)
    assert t["ankle_dorsiflexion"] == pytest.approx(0.5 * t_full["ankle_dorsiflexion"], rel=1e-9)
    assert t["knee_extension"] == pytest.approx(t_full["knee_extension"], rel=1e-9)


@pytest.mark.parametrize("delta", [0.02, 0.05, 0.1, 0.2])
def test_cuff_force_is_zero_aligned_and_grows_with_misalignment_as_stiffness_says(suspended, delta):
    physics = suspended
    physics.data.qpos[:] = 0.0
    physics.data.qvel[:] = 0.0
    physics.forward()
    assert all(np.linalg.norm(physics.cuff_force(n)) < 1e-12 for n in physics.cuff_names)
    assert np.allclose(physics.interaction_torques(), 0.0)
    cfg = SceneConfig()
    user = cfg.user
    exo_hip = physics.indices.exo_qpos[0]  # left hip
    physics.data.qpos[exo_hip] = delta
    physics.forward()
    r = 0.5 * user.segment("thigh").length  # thigh cuff at mid-thigh
    stretch = 2.0 * r * math.sin(delta / 2.0)  # chord of the arc the exo's cuff site moved along
    assert np.linalg.norm(physics.cuff_force("left_thigh")) == pytest.approx(cfg.cuff_stiffness * stretch, rel=1e-9)
    # The cuff pulls the exo back: a restoring torque on the exo's hip, none on the other side.
    tau = physics.cuff_exo_torque("left_thigh")
    assert tau[0] < 0 and tau[1] == 0.0
    assert tau[0] == pytest.approx(-cfg.cuff_stiffness * stretch * r * math.cos(delta / 2.0), rel=1e-9)
    assert np.linalg.norm(physics.cuff_force("right_thigh")) < 1e-12
    physics.data.qpos[:] = 0.0
    physics.forward()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [(dict(strength=0.0), "strength"), (dict(strength=-1.0), "strength"), (dict(height_m=1.3), "height_m"),
     (dict(height_m=2.1), "height_m"), (dict(mass_kg=30.0), "mass_kg"), (dict(mass_kg=160.0), "mass_kg"),
     (dict(sex="other"), "sex")],
)
def test_invalid_user_configs_name_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        UserConfig(**kwargs)


def test_unknown_group_and_out_of_range_users_are_refused():
    with pytest.raises(ConfigError, match="calf_raisers"):
        UserConfig.from_dict({"groups": {"calf_raisers": 0.5}})
    with pytest.raises(ConfigError, match="hip_flexors"):
        GroupStrength(hip_flexors=0.0)
    with pytest.raises(ConfigError, match=r"UserConfig.height_m must lie in \[1.55, 1.91\] m"):
        UserConfig(height_m=1.45)


@pytest.mark.parametrize("height", HEIGHT_RANGE_M)
def test_every_valid_height_fits_the_exo(height):
    """The validated statures are the ones the exo really fits: both ends pass fit_to_user, and a
    little beyond them the exo itself refuses (so the range is not narrower than it must be)."""
    fit_to_user(UserConfig(height_m=height))
    beyond = height + (-0.01 if height == HEIGHT_RANGE_M[0] else 0.01)
    with pytest.raises(ConfigError, match="adjustment range"):
        fit_to_user(_unchecked_user(beyond))


def _unchecked_user(height):
    """A UserConfig that skips validation, to probe the exo's own fit check beyond the range."""
    user = object.__new__(UserConfig)
    for f in dataclasses.fields(UserConfig):
        object.__setattr__(user, f.name, getattr(UserConfig(), f.name))
    object.__setattr__(user, "height_m", height)
    return user
    with pytest.raises(ConfigError, match="mode"):
        SceneConfig(mode="flying")


def test_accessors_read_named_quantities(treadmill):
    physics = treadmill
    physics.reset()
    physics.set_exo_targets(np.array([0.3, -0.1, 0.5, 0.2]))
    physics.set_muscle_excitations(np.full(18, 0.2))
    for _ in range(200):
        physics.step()
    q = physics.exo_joint_angles()
    assert q[0] > 0.15 and q[2] > 0.25  # PD tracks toward its targets
    assert physics.exo_joint_angle("left", "hip") == q[0]
    assert physics.human_joint_angle("left", "hip") == physics.human_joint_angles()[HUMAN_JOINT_ORDER.index("left_hip")]
    assert np.all(np.abs(physics.motor_torques()) <= physics.motor_torque_limits + 1e-9)
    assert np.all(physics.muscle_activations() > 0.1) and np.all(physics.muscle_forces() <= 0)
    assert set(physics.root_position()) == {"x", "z", "pitch"}
    with pytest.raises(KeyError, match="unknown cuff"):
        physics.cuff_force("left_ankle")


@pytest.mark.parametrize("camera", ["side", "front"])
def test_headless_rendering(treadmill, camera):
    treadmill.forward()
    frame = treadmill.render(height=120, width=160, camera_id=camera)
    assert frame.shape == (120, 160, 3) and frame.std() > 5  # not a blank image


def test_optional_ankle_foot_orthosis():
    physics = make_physics(SceneConfig(afo=True))
    m, d = physics.model.ptr, physics.data.ptr
    physics.forward()
    assert set(physics.cuff_names) >= {"left_foot", "right_foot"}
    assert all(abs(physics.cuff_tension(n)) < 1e-9 for n in physics.cuff_names)
    assert m.nv == 19  # two passive AFO ankles on top of the default 17 DOFs
    exo = sum(m.body_mass[i] for i in range(m.nbody) if m.body(i).name.startswith("indego/"))
    assert 12.0 < exo < 13.0  # FDA 510(k) K152416 / Parker et al.: 26 lb ≈ 11.8–13 kg, with the orthoses
    # Dorsiflexing the human foot stretches the foot strap: the AFO follows through its cuff.
    ankle = physics.indices.human_qpos[HUMAN_JOINT_ORDER.index("left_ankle")]
    d.qpos[ankle] = 0.2
    physics.forward()
    assert physics.cuff_tension("left_foot") < -1.0 and abs(physics.cuff_tension("right_foot")) < 1e-9


def test_integrator_is_configurable_and_validated():
    assert make_physics(SceneConfig(mode="suspended")).model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    rk4 = make_physics(SceneConfig(mode="suspended", integrator="RK4"))
    assert rk4.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ConfigError, match="integrator"):
        SceneConfig(integrator="verlet")


@pytest.mark.slow
def test_default_integrator_converges_at_first_order_to_a_fine_reference():
    """Halving the step halves the error against a 0.5 ms reference: the 5 ms default sits on the
    asymptotic branch (its error is discretization, not instability) — bench integrator's premise."""
    import dataclasses

    from exo_hri_bench.perf.integrator import nominal_trial

    base = SceneConfig()
    ref = nominal_trial(dataclasses.replace(base, timestep=0.0005, integrator="implicitfast"), 1.0, 0.005, 0)
    errs = []
    for dt in (0.005, 0.0025):
        run = nominal_trial(dataclasses.replace(base, timestep=dt), 1.0, 0.005, 0)
        assert run["warnings"] == 0
        errs.append(float(np.sqrt(np.mean((run["torques"] - ref["torques"]) ** 2))))
    assert 0.3 < errs[1] / errs[0] < 0.7
    with pytest.raises(ValueError, match="multiple"):
        nominal_trial(base, 1.0, 0.007, 0)
