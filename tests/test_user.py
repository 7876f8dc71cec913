"""Simulated users act through their muscles: pulses assist, resist or relax, limited by strength.

Step by step, with the user's Python statement (tests/oracle/plant.py, which the compiled plant is
held to bit for bit in tests/test_compiled_plant.py)."""

import mujoco
import numpy as np
import pytest
from oracle.plant import PythonUser, gait_motion, python_plant

from exo_hri_bench.icpg.cpg import ICPG, ICPGParams
from exo_hri_bench.icpg.targets import fourier_to_exo_targets
from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.user.interacting import InteractingUser, InteractionConfig


def _interaction_energy(strength: float, desired: float, torque: float = 25.0, seconds: float = 6.0):
    """Ground-truth ∫ τ_cuff·q̇ on the exo joints (J) while the exo walks at Ω = 1.5 rad/s."""
    physics = make_physics(SceneConfig(user=UserConfig(strength=strength), mode="suspended"))
    m, d = physics.model.ptr, physics.data.ptr
    cpg = ICPG(ICPGParams(dt=m.opt.timestep))
    shipped = InteractingUser(physics, InteractionConfig(effort_nm=torque, band_rad_s=0.1))
    shipped.reset(cpg.state.omega, np.random.default_rng(0))
    user = PythonUser(shipped, physics)
    energy, pushes = 0.0, set()
    ref = fourier_to_exo_targets(cpg.joint_references())
    for _ in range(round(seconds / m.opt.timestep)):
        cpg.step(0.0)
        ref, before = fourier_to_exo_targets(cpg.joint_references()), ref
        physics.set_exo_targets(ref)
        user.control(cpg.state.omega, desired, gait_motion((ref - before) / m.opt.timestep))
        v = physics.exo_joint_velocities()
        mujoco.mj_step(m, d)
        energy += float(physics.interaction_torques() @ v) * m.opt.timestep
        pushes.add(user.pushing)
    return energy, pushes


@pytest.mark.slow
def test_users_assist_when_too_slow_resist_when_too_fast_and_relax_in_band():
    passive, p0 = _interaction_energy(1.0, desired=1.5)  # Ω = 1.5 is inside the band: relaxed
    assist, p1 = _interaction_energy(1.0, desired=2.0)
    resist, p2 = _interaction_energy(1.0, desired=1.0)
    assert p0 == {0.0} and 1.0 in p1 and -1.0 in p2
    assert assist > passive + 5.0 > resist + 10.0  # J over 6 s


@pytest.mark.slow
def test_a_weak_user_cannot_push_as_hard_as_a_strong_one():
    passive, _ = _interaction_energy(1.0, desired=1.5)
    strong, _ = _interaction_energy(1.0, desired=2.0, torque=60.0)
    weak, _ = _interaction_energy(0.1, desired=2.0, torque=60.0)
    assert strong - passive > 2.0 * (weak - passive) > 0.0


@pytest.mark.slow
def test_a_fatiguing_user_delivers_less_and_less():
    """Continuous maximal pushing for 60 s: with 3CC-r fatigue the activation reaching the muscles falls
    from the first 10 s to the last, ends well below a fresh user's in the same trial, and their
    capacity drops; without fatigue it does not fall."""
    from exo_hri_bench.user.fatigue import FatigueConfig

    def windows(fatigue):
        physics = make_physics(SceneConfig(mode="suspended"))
        m, d = physics.model.ptr, physics.data.ptr
        cpg = ICPG(ICPGParams(dt=m.opt.timestep))
        cfg = InteractionConfig(effort_nm=200.0, band_rad_s=0.1, pulse_period_s=0.5, pulse_duration_s=0.5,
                                fatigue=fatigue)
        shipped = InteractingUser(physics, cfg)
        shipped.reset(cpg.state.omega, np.random.default_rng(0))
        user = PythonUser(shipped, physics)
        activation = np.zeros(6)
        ref = fourier_to_exo_targets(cpg.joint_references())
        for k in range(round(60.0 / m.opt.timestep)):
            cpg.step(0.0)
            ref, before = fourier_to_exo_targets(cpg.joint_references()), ref
            physics.set_exo_targets(ref)
            user.control(cpg.state.omega, 2.5, gait_motion((ref - before) / m.opt.timestep))
            mujoco.mj_step(m, d)
            activation[int(k * m.opt.timestep // 10.0)] += physics.muscle_activations().mean()
        return activation, shipped

    (tired, user), (fresh, _) = windows(FatigueConfig()), windows(None)
    assert tired[-1] < tired[0] and tired[-1] < 0.93 * fresh[-1] and user.fatigue.capacity.min() < 0.8
    assert fresh[-1] >= fresh[0]


def test_interaction_config_validation():
    with pytest.raises(ValueError, match="pulse_duration_s"):
        InteractionConfig(pulse_duration_s=1.0, pulse_period_s=0.5)


def test_redundancy_capacities_are_the_muscles_present_force_length_velocity():
    """The solve's force capacity is what MuJoCo's muscles can pull right now: F_max × strength × FLV,
    so capacity × activation plus the passive force is the actuator force MuJoCo computes."""
    from exo_hri_bench.user.redundancy import MuscleRedundancySolver

    physics = make_physics(SceneConfig(mode="suspended", user=UserConfig(strength=0.7)))
    m, d = physics.model.ptr, physics.data.ptr
    rng = np.random.default_rng(3)
    physics.set_muscle_excitations(rng.uniform(0.2, 1.0, len(physics.muscle_names)))
    d.qvel[physics.indices.human_dof] = rng.normal(0.0, 1.0, 6)
    for _ in range(30):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    solver = MuscleRedundancySolver(physics, 1e-2)
    flv = solver.force_length_velocity()
    assert np.all(flv >= 0.0) and np.ptp(flv) > 0.05  # the state matters
    mus = physics.indices.muscles
    passive = np.array([-mujoco.mju_muscleBias(d.actuator_length[a], m.actuator_lengthrange[a], m.actuator_acc0[a],
                                               m.actuator_biasprm[a, :9]) for a in mus])
    active = solver.capacity * flv * d.act[physics.indices.muscle_act]
    np.testing.assert_allclose(active + passive, -d.actuator_force[mus], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("wanted", [0.5, 3.0])  # resisting, assisting
def test_a_push_produces_the_torque_the_user_asks_for(wanted):
    """On the treadmill, inside the device loop: the muscle torque the simulator produces follows the
    torque the user asked for. (A push that followed the limb's own velocity chattered through the
    neural delay; its produced and asked torque correlated at −0.4 while resisting.)"""
    from exo_hri_bench.control.episode import Episode, LoopConfig
    from exo_hri_bench.specs.taskspec import load_task

    spec = load_task("strong_muscle")
    physics = make_physics(SceneConfig(user=spec.user.body))
    # the oracle plant: its solver is the one spied on (the compiled loop gives the same numbers)
    with python_plant():
        loop = Episode(physics, spec.user, LoopConfig(sensors="noise_free"), spec.reward_config())
    asked, produced = [], []
    plant = loop.device.plant

    def spy(tau, solve):
        asked.append(tau.copy())
        produced.append(physics.data.qfrc_actuator[physics.indices.human_dof].copy())
        return solve(tau)

    reset = plant.reset

    def reset_and_spy(targets):  # each episode's oracle user gets the spied solve
        reset(targets)
        solve = plant._user.solve
        plant._user.solve = lambda tau: spy(tau, solve)

    plant.reset = reset_and_spy
    loop.reset((wanted,), 4.0, np.random.default_rng(0))
    while not loop.done:
        loop.run_agent_period(0.0)
    # what the muscles deliver now was asked for one neural delay plus activation (≈ 30 ms) ago
    asked, produced = np.array(asked)[:-3], np.array(produced)[3:]
    for j in (0, 1, 3, 4):  # hips and knees
        assert np.corrcoef(asked[:, j], produced[:, j])[0, 1] > 0.6
