"""The device loop: blocked pieces equal their one-sample forms, energy sources, users, divergence."""

from __future__ import annotations

import numpy as np
import pytest

import exo_hri_bench  # noqa: F401
from exo_hri_bench.control.episode import Episode, LoopConfig
from exo_hri_bench.estimation.exo_dynamics import ExoDynamics
from exo_hri_bench.estimation.inverse_dynamics import InverseDynamicsEstimator, SensorFault
from exo_hri_bench.estimation.sensors import SensorConfig, SensorModel
from exo_hri_bench.icpg.cpg import ICPG, ICPGParams, phase_velocity
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.perf.estimation import run_trial
from exo_hri_bench.user.profile import UserProfile
from exo_hri_bench.validation import ConfigError


def test_cpg_rollout_is_semi_implicit_euler_of_eq2_with_the_coupling_formula():
    p = ICPGParams(dt=0.005)
    cpg = ICPG(p)
    cpg.reset(state=cpg.initial_state())
    cpg.state.phase = cpg.state.phase + np.array([0.0, 0.3, -0.2, 0.1])  # off the locked state
    ref = cpg.state.copy()
    roll = cpg.rollout(60.0, 40)
    w, wd, r, rd, ph = ref.omega, ref.omega_dot, ref.rho, ref.rho_dot, ref.phase.copy()
    g = p.gamma_omega
    for k in range(40):
        wdd = g * (0.25 * g * (p.omega_ss + p.psi_omega * 60.0 - w) - wd)
        rdd = p.gamma_rho * (0.25 * p.gamma_rho * (p.amplitude_ss + p.psi_rho * 60.0 - r) - rd)
        wd, rd = wd + p.dt * wdd, rd + p.dt * rdd
        w, r = w + p.dt * wd, r + p.dt * rd
        ph = ph + p.dt * phase_velocity(ph, w, p)
        assert roll["omega"][k] == pytest.approx(w, abs=1e-12) and roll["rho"][k] == pytest.approx(r, abs=1e-12)
        np.testing.assert_allclose(roll["phase"][k], ph, atol=1e-12)
    q_batch = cpg.joint_references(roll["phase"], roll["rho"])
    np.testing.assert_allclose(q_batch[7], cpg.joint_references(roll["phase"][7], roll["rho"][7]), atol=1e-15)


def test_block_estimator_and_block_sensors_equal_their_streaming_forms():
    user, sens = UserConfig(), SensorConfig.realistic()
    tr = run_trial(user, sens, duration_s=1.0, keep_samples=True)
    stream = InverseDynamicsEstimator(ExoDynamics(user, floating=True), sens)
    block = InverseDynamicsEstimator(ExoDynamics(user, floating=True), sens)
    ref = [stream.update(s) for s in tr.samples]
    t = np.array([s.t for s in tr.samples])
    v = np.array([s.values for s in tr.samples])
    outs = [block.update_block(t[a:a + 17], v[a:a + 17]) for a in range(0, len(t), 17)]
    # bit for bit: the block runs the stream's sample-by-sample filter (compiled or not)
    np.testing.assert_array_equal(np.vstack([o[0] for o in outs]), np.array([e.torque for e in ref]))
    np.testing.assert_array_equal(np.vstack([o[2] for o in outs]), np.array([e.energy for e in ref]))
    # blocks of any length, a lone first sample included, leave the same state as the stream
    ragged = InverseDynamicsEstimator(ExoDynamics(user, floating=True), sens)
    cuts = [0, 1, 2, 9, 30, len(t)]
    torques = [ragged.update_block(t[a:b], v[a:b])[0] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    np.testing.assert_array_equal(np.vstack(torques), np.array([e.torque for e in ref]))
    np.testing.assert_array_equal(ragged.joint_velocities, stream.joint_velocities)
    np.testing.assert_array_equal(ragged.last_state, stream.last_state)
    assert all(x.shape == (0, 4) for x in ragged.update_block(t[:0], v[:0]))  # an empty block is no sample
    # and the same blocks again give the same numbers bit for bit
    again = InverseDynamicsEstimator(ExoDynamics(user, floating=True), sens)
    outs2 = [again.update_block(t[a:a + 17], v[a:a + 17]) for a in range(0, len(t), 17)]
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(outs, outs2, strict=True))
    # a bad block is refused whole and changes nothing
    before = block._x.copy()
    bad = v[:3].copy()
    bad[1, 5] = np.nan
    with pytest.raises(SensorFault, match="motor torques"):
        block.update_block(t[:3] + 10.0, bad)
    with pytest.raises(SensorFault, match="backwards"):
        block.update_block(t[:3], v[:3])
    assert np.array_equal(block._x, before)
    # one block of noise equals the same noise drawn sample by sample
    true = v[:10].copy()
    a = SensorModel(sens, np.random.default_rng(3)).measure(true)
    m = SensorModel(sens, np.random.default_rng(3))
    b = np.vstack([m.measure(true[i:i + 1]) for i in range(10)])
    assert np.array_equal(a, b)


def _loop(profile: UserProfile, **cfg) -> Episode:
    physics = make_physics(SceneConfig(user=profile.body))
    return Episode(physics, profile, LoopConfig(**cfg), RewardConfig())


def test_ground_truth_energy_source_and_the_estimate_track_the_same_energy():
    profile = UserProfile(effort_nm=40.0, band_rad_s=0.05)
    loop = _loop(profile, energy_source="ground_truth")
    loop.reset((2.0,), 5.0, np.random.default_rng(0))
    assert loop.time_s == 0.0 and loop.energy == 0.0 and loop.cpg.state.omega == pytest.approx(1.5, abs=1e-3)
    while not loop.done:
        loop.run_agent_period(0.0)
    rec = loop.record()
    assert loop.energy_used == loop.energy_true
    # a user who wants 2.0 rad/s while the gait holds 1.5 assists: positive interaction energy
    assert rec["energy_true"][-1] > 10.0 and np.mean(rec["user_pushing"] > 0) > 0.2
    # the estimator's energy follows the truth (its benchmark, #4, bounds the torque error)
    corr = np.corrcoef(rec["energy"], rec["energy_true"])[0, 1]
    assert corr > 0.95
    with pytest.raises(ConfigError, match="segment_s"):
        loop.reset((2.0,), 5.05, np.random.default_rng(0))


def test_a_weak_user_delivers_far_less_interaction_energy_than_a_strong_one():
    energy = {}
    for name, strength in (("weak", 0.1), ("strong", 1.5)):
        loop = _loop(UserProfile(body=UserConfig(strength=strength), effort_nm=120.0, band_rad_s=0.05),
                     energy_source="ground_truth")
        loop.reset((2.1,), 4.0, np.random.default_rng(1))
        while not loop.done:
            loop.run_agent_period(0.0)
        energy[name] = loop.energy_true
    assert energy["strong"] > 3.0 * energy["weak"] > 0.0


def test_a_diverging_simulation_truncates_with_physics_error():
    """A NaN state raises MuJoCo's warning inside the period; the compiled plant reports it from C."""
    from exo_hri_bench.envs.indego import IndegoEnv

    env = IndegoEnv("weak_muscle")
    env.reset(seed=0)
    env.physics.data.qvel[:] = np.nan
    obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert trunc and not term
    assert info["physics_error"] and "diverged" in info["physics_error"]
    assert np.all(np.isfinite(obs)) and np.isfinite(r)
    assert info["episode_metrics"]["physics_error"] == info["physics_error"]
