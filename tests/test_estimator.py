"""Pinocchio exo dynamics and the inverse-dynamics interaction-torque estimator."""

import mujoco
import numpy as np
import pytest

from exo_hri_bench.estimation.exo_dynamics import ExoDynamics, ModelMismatch
from exo_hri_bench.estimation.inverse_dynamics import Estimate, InverseDynamicsEstimator, SensorFault
from exo_hri_bench.estimation.sensors import SensorConfig, SensorSample
from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.perf.estimation import TRIAL_USERS, run_trial, trial_metrics
from exo_hri_bench.validation import ConfigError


def _exo_indices(physics, dyn):
    m = physics.model.ptr
    names = [m.joint(i).name for i in range(m.njnt)]
    jids = [names.index("indego/" + n + ("/" if n.startswith("root") else "")) for n in dyn.dof_names]
    return np.array([m.jnt_qposadr[j] for j in jids]), np.array([m.jnt_dofadr[j] for j in jids])


@pytest.mark.parametrize("mode", ["treadmill", "suspended"])
def test_pinocchio_and_mujoco_dynamics_agree(mode):
    physics = make_physics(SceneConfig(mode=mode))
    m, d = physics.model.ptr, physics.data.ptr
    dyn = ExoDynamics(floating=mode == "treadmill")
    qadr, vadr = _exo_indices(physics, dyn)
    rng = np.random.default_rng(1)
    M = np.zeros((m.nv, m.nv))
    for _ in range(25):
        d.qpos[:] = rng.uniform(-0.5, 0.5, m.nq)
        d.qvel[:] = rng.normal(0, 2, m.nv)
        mujoco.mj_forward(m, d)
        q, v = d.qpos[qadr].copy(), d.qvel[vadr].copy()
        mujoco.mj_fullM(m, M, d.qM) if hasattr(d, "qM") else mujoco.mj_fullM(m, d, M)
        assert np.max(np.abs(M[np.ix_(vadr, vadr)] - dyn.mass_matrix(q))) < 1e-8
        assert np.max(np.abs(d.qfrc_bias[vadr] - dyn.bias(q, v))) < 1e-8
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        assert np.max(np.abs(d.qfrc_bias[vadr] - dyn.gravity(q))) < 1e-8


def test_perfect_model_and_true_accelerations_recover_ground_truth_exactly():
    """With the true (q, q̇, q̈) and motor torque, eq. (1) gives the cuffs' torque to 1e−6 N·m."""
    from exo_hri_bench.icpg.cpg import ICPG, ICPGParams
    from exo_hri_bench.icpg.targets import fourier_to_exo_targets
    from exo_hri_bench.user.interacting import GaitIntentUser

    physics = make_physics(SceneConfig())
    m, d = physics.model.ptr, physics.data.ptr
    dyn = ExoDynamics()
    qadr, vadr = _exo_indices(physics, dyn)
    cpg, user = ICPG(ICPGParams(dt=m.opt.timestep)), GaitIntentUser(physics)
    compared, worst = 0, 0.0
    for _ in range(600):
        cpg.step(0.0)
        physics.set_exo_targets(fourier_to_exo_targets(cpg.joint_references()))
        user.control()
        q, v = d.qpos[qadr].copy(), d.qvel[vadr].copy()
        mujoco.mj_step(m, d)
        if np.any(np.abs(d.qfrc_constraint[vadr]) > 0):  # a hard stop is not a cuff force (documented)
            continue
        est = dyn.interaction_torque(q, v, d.qacc[vadr].copy(), physics.motor_torques())
        worst = max(worst, float(np.max(np.abs(est - physics.interaction_torques()))))
        compared += 1
    assert compared > 500 and worst < 1e-6
    assert np.max(np.abs(physics.interaction_torques())) > 1.0  # the cuffs do carry load


@pytest.mark.slow
def test_noise_free_and_realistic_errors_are_within_their_bounds():
    noise_free = trial_metrics(run_trial(TRIAL_USERS["weak"], SensorConfig.noise_free(), duration_s=4.0))
    realistic = trial_metrics(run_trial(TRIAL_USERS["weak"], SensorConfig.realistic(), duration_s=4.0, seed=3))
    assert noise_free["nrmse"] < 0.05 and noise_free["correlation"] > 0.99
    # Realistic: the 0.3 N·m motor-torque noise passes straight into τ̂, so the RMSE cannot be below it;
    # encoder noise amplified by the twice-differentiating filter and the inertia adds a few N·m. The
    # issue's 0.15 NRMSE is the upper bound.
    assert 0.3 * 0.9 < realistic["rmse_nm"] and realistic["nrmse"] < 0.15
    assert realistic["rmse_nm"] > noise_free["rmse_nm"]


def test_sensors_at_a_lower_rate_than_physics():
    slow = SensorConfig(rate_hz=100.0)
    tr = run_trial(TRIAL_USERS["weak"], slow, duration_s=3.0)
    assert len(tr.t) == 300 and tr.t[1] - tr.t[0] == pytest.approx(0.01)
    assert trial_metrics(tr)["nrmse"] < 0.15
    with pytest.raises(ValueError, match="whole number of physics steps"):
        run_trial(TRIAL_USERS["weak"], SensorConfig(rate_hz=150.0), duration_s=1.0)


def test_energy_integral_matches_an_analytic_case():
    """Synthetic stream on a fixed hip module: q = A sin ωt on every joint, motor torque chosen so the
    human's torque is B sin ωt. Then E_i(T) − E_i(t0) = ∫ B sin(ωt) A ω cos(ωt) dt = (A B / 2) sin²(ωT)
    for ωt0 = π (the filter has settled by t0 = 1 s; it starts from rest, so earlier is a transient)."""
    dyn = ExoDynamics(floating=False)
    sensors = SensorConfig.noise_free()
    est = InverseDynamicsEstimator(dyn, sensors)
    amp, torque_amp, w, dt = 0.3, 5.0, 2.0 * np.pi * 0.5, sensors.dt
    q0 = np.array([0.2, 0.2, 0.6, 0.6])
    T = 3.3
    for k in range(round(T / dt) + 1):
        t = k * dt
        qj = q0 + amp * np.sin(w * t)
        vj = amp * w * np.cos(w * t) * np.ones(4)
        aj = -amp * w * w * np.sin(w * t) * np.ones(4)
        q, v, a = np.zeros(4), np.zeros(4), np.zeros(4)
        q[dyn.joint_dofs], v[dyn.joint_dofs], a[dyn.joint_dofs] = qj, vj, aj
        tau_h = torque_amp * np.sin(w * t) * np.ones(4)
        motor = dyn.interaction_torque(q, v, a, np.zeros(4)) - tau_h
        out = est.update(SensorSample(t, qj, motor))
        if k == round(1.0 / dt):
            e0 = out.energy.copy()
    analytic = amp * torque_amp / 2.0 * np.sin(w * T) ** 2
    # The causal filter's acceleration lags; times the hips' large inertia it leaves a torque error in
    # phase with q̇ that the integral accumulates (≈3 % at the hips, <1 % at the knees here).
    assert out.energy - e0 == pytest.approx(np.full(4, analytic), rel=0.05)
    assert out.energy_total - e0.sum() == pytest.approx(4 * analytic, rel=0.05)
    # and the estimate itself is tight once settled
    assert np.max(np.abs(out.torque - torque_amp * np.sin(w * T))) < 0.05


@pytest.mark.slow
def test_model_mismatch_degrades_accuracy_monotonically():
    errors = [trial_metrics(run_trial(TRIAL_USERS["strong"], SensorConfig.noise_free(), duration_s=3.0,
                                      mismatch=ModelMismatch(mass_error_pct=p, com_error_pct=p)))["nrmse"]
              for p in (0.0, 10.0, 25.0, 50.0)]
    assert all(a < b for a, b in zip(errors, errors[1:], strict=False)), errors
    with pytest.raises(ConfigError, match="mass_error_pct"):
        ModelMismatch(mass_error_pct=-100.0)


def test_bad_samples_raise_clear_errors_and_lose_nothing():
    dyn = ExoDynamics(UserConfig(), floating=False)
    est = InverseDynamicsEstimator(dyn, SensorConfig.realistic())
    z = np.zeros(4)
    est.update(SensorSample(0.0, z + 0.1, z))
    est.update(SensorSample(0.005, z + 0.1, z))
    with pytest.raises(SensorFault, match="encoder"):
        est.update(SensorSample(0.010, np.array([0.1, np.nan, 0.1, 0.1]), z))
    with pytest.raises(SensorFault, match="motor torque"):
        est.update(SensorSample(0.010, z + 0.1, np.array([0, np.inf, 0, 0])))
    with pytest.raises(SensorFault, match="backwards"):
        est.update(SensorSample(0.004, z + 0.1, z))
    with pytest.raises(SensorFault, match="timeout"):
        est.update(SensorSample(0.5, z + 0.1, z))
    with pytest.raises(SensorFault, match="needs 8 values"):
        est.update(SensorSample(0.010, z, z, np.zeros(4)))
    # The rejected samples changed nothing: the next good sample continues the stream.
    fresh = InverseDynamicsEstimator(dyn, SensorConfig.realistic())
    for t in (0.0, 0.005, 0.010):
        ref = fresh.update(SensorSample(t, z + 0.1, z))
    assert np.array_equal(est.update(SensorSample(0.010, z + 0.1, z)).torque, ref.torque)
    floating = InverseDynamicsEstimator(ExoDynamics(), SensorConfig.realistic())
    with pytest.raises(SensorFault, match="needs 12 values"):
        floating.update(SensorSample(0.0, z, z))


@pytest.mark.slow
def test_learned_estimator_trains_on_other_users_and_generalizes():
    import subprocess
    import sys

    from exo_hri_bench.estimation.learned import LearnedConfig, LearnedEstimator
    from exo_hri_bench.perf.estimation import training_streams

    # importing the learned estimator does not import torch; only fit() does
    code = "import sys, exo_hri_bench.estimation.learned; print('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"
    sensors = SensorConfig.realistic()
    est = LearnedEstimator(ExoDynamics(), sensors, LearnedConfig(epochs=150))
    with pytest.raises(RuntimeError, match="before fit"):
        est.update(SensorSample(0.0, np.zeros(4), np.zeros(4), np.zeros(4)))
    info = est.fit(training_streams(3.0, sensors, seed=0))
    assert info["n_samples"] == 4 * 600
    held_out = trial_metrics(run_trial(TRIAL_USERS["weak"], sensors, duration_s=3.0, seed=7, estimator=est))
    assert held_out["nrmse"] < 0.1 and held_out["correlation"] > 0.95


def test_lag_metric_recovers_a_known_delay():
    from exo_hri_bench.perf.estimation import _lag_ms

    t = np.arange(0, 10, 0.005)
    true = np.stack([np.sin(2 * np.pi * 0.7 * t), np.cos(2 * np.pi * 1.3 * t)], axis=1)
    late = np.stack([np.sin(2 * np.pi * 0.7 * (t - 0.0123)), np.cos(2 * np.pi * 1.3 * (t - 0.0123))], axis=1)
    assert _lag_ms(true, late, 0.005) == pytest.approx(12.3, abs=0.3)
    assert _lag_ms(late, true, 0.005) == pytest.approx(-12.3, abs=0.3)
    assert _lag_ms(true, true, 0.005) == 0.0


def test_simulated_exo_interface():
    from exo_hri_bench.estimation.sensors import SensorModel
    from exo_hri_bench.simulator.device import SimulatedExo

    physics = make_physics(SceneConfig())
    exo = SimulatedExo(physics, SensorModel(SensorConfig.noise_free(), np.random.default_rng(0)))
    with pytest.raises(RuntimeError, match="before the first advance"):
        exo.read()
    exo.write(np.array([0.4, 0.2, -0.1, 0.3]))
    # the sensed torque is the servo's law: identical to MuJoCo's actuator force for this state and command
    physics.forward()
    assert np.allclose(exo.motor_torque(), physics.motor_torques(), atol=1e-12)
    q0 = physics.exo_joint_angles()
    exo.advance()
    s = exo.read()
    assert s.t == 0.0 and exo.now() == pytest.approx(0.005)  # a sample arrives one period after it is taken
    assert np.array_equal(s.q, q0) and s.base is not None
    tau, v = exo.ground_truth()
    assert tau.shape == (4,) and v.shape == (4,)
    with pytest.raises(ValueError, match="whole number"):
        SimulatedExo(physics, SensorModel(SensorConfig(rate_hz=150.0), np.random.default_rng(0)))


def test_batched_rnea_equals_a_loop_of_rnea():
    """The block path's one call to Pinocchio's rneaInParallel gives what a loop of rnea gives."""
    est = InverseDynamicsEstimator(ExoDynamics(UserConfig(), floating=True), SensorConfig.realistic())
    nv = est._model.nv
    wide = np.random.default_rng(1).normal(size=(21, 3 * nv + 8))  # strided views, as the block path passes
    q, v, a = wide[:, :nv], wide[:, nv:2 * nv], wide[:, 2 * nv:3 * nv]
    loop = np.array([est._pin.rnea(est._model, est._data, *row) for row in zip(q, v, a, strict=True)])
    for n in (21, 3):  # two block lengths
        out = est._rnea_buffer(n)
        est._pin.rneaInParallel(1, est._pool, q[:n].T, v[:n].T, a[:n].T, out)
        np.testing.assert_array_equal(out.T, loop[:n])


def test_compiled_block_energy_equals_numpy_bit_for_bit():
    """csrc/estimator.c (checks, filters, torque, velocity and energy of a block) against the numpy
    oracle (tests/oracle/estimator.py), over blocks of 1 to 30 samples from a first sample on, mixed
    with one-sample updates, on noisy sensor values; and the same complaint about faulty blocks."""
    from oracle import estimator as oracle

    fast, state = (InverseDynamicsEstimator(ExoDynamics(UserConfig(), floating=True), SensorConfig.realistic())
                   for _ in range(2))

    class Ref:  # the oracle on its own estimator's state, behind the estimator's two calls
        def update_block(self, t, values):
            return oracle.update_block(state, t, values)

        def update(self, s):
            tau, vel, energy = oracle.update_block(state, np.array([s.t]), s.values[None])
            return Estimate(s.t, tau[0], vel[0], energy[0])

    ref = Ref()
    rng = np.random.default_rng(3)
    t0 = 0.0
    for k in range(120):
        n = int(rng.integers(1, 31))
        t = t0 + 0.005 * (np.arange(n) + 1)
        values = rng.normal(size=(n, 12)) * np.array([0.5] * 4 + [20.0] * 4 + [0.1, 0.5, 1.0, 1.0])
        if k % 7 == 3:  # a single streamed sample now and then: the carried state is shared
            s = SensorSample(t[0], values[0, :4], values[0, 4:8], values[0, 8:])
            a, b = fast.update(s), ref.update(s)
            np.testing.assert_array_equal(a.energy, b.energy)
            t, values = t[1:], values[1:]
        if k % 5 == 1:  # read-only inputs take another way to their address
            t.setflags(write=False)
            values.setflags(write=False)
        for x, y in zip(fast.update_block(t, values), ref.update_block(t, values), strict=True):
            np.testing.assert_array_equal(x, y)
        t0 += 0.005 * n
    assert len(fast._native_blocks) > 10  # many block lengths went through C
    np.testing.assert_array_equal(fast._energy, state._energy)
    # faults: the same complaint from the C checks and the numpy ones, and nothing lost
    t = t0 + 0.005 * (np.arange(5) + 1)
    good = rng.normal(size=(5, 12))
    nan, back, late = good.copy(), t.copy(), t.copy()
    nan[3, 9] = np.nan
    back[2] = back[1]
    late[4] += 0.2
    for times, values in ((t, nan), (back, good), (late, good)):
        messages = []
        for est in (fast, ref):
            with pytest.raises(SensorFault) as err:
                est.update_block(times, values)
            messages.append(str(err.value))
        assert messages[0] == messages[1]
    for x, y in zip(fast.update_block(t, good), ref.update_block(t, good), strict=True):
        np.testing.assert_array_equal(x, y)


def test_compiled_sensor_readings_equal_numpy_bit_for_bit():
    """csrc/sensors.c against the numpy oracle (tests/oracle/sensors.py): noise, gain error,
    quantization; and a noise-free model draws nothing and reads the truth (quantized)."""
    from oracle import sensors as oracle

    from exo_hri_bench.estimation.sensors import SensorModel

    true = np.random.default_rng(6).normal(size=(40, 12)) * 3.0
    for cfg in (SensorConfig.realistic(), SensorConfig(torque_gain_error=0.03, encoder_bits=10)):
        model, rng = SensorModel(cfg, np.random.default_rng(5)), np.random.default_rng(5)
        for width in (12, 8):
            z = rng.standard_normal((40, width))
            np.testing.assert_array_equal(model.measure(true[:, :width]), oracle.measure(cfg, true[:, :width], z))
    quiet = SensorConfig.noise_free()
    rng = np.random.default_rng(1)
    model = SensorModel(quiet, rng)
    state = rng.bit_generator.state
    np.testing.assert_array_equal(model.measure(true), oracle.measure(quiet, true, np.zeros_like(true)))
    assert rng.bit_generator.state == state
