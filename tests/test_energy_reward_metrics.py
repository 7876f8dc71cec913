"""Pure math: HRI energy (eq. 3), averages, step detector (eq. 13), reward (eq. 11–12), metrics."""

from dataclasses import replace

import numpy as np
import pytest

from exo_hri_bench.icpg import metrics
from exo_hri_bench.icpg.energy import DelayLine, EnergyIntegrator, MovingAverage, StepDetector, cumulative_energy
from exo_hri_bench.icpg.rewards import TERM_NAMES, RewardConfig, reward_terms, total_reward
from exo_hri_bench.validation import ConfigError


def test_energy_of_sinusoid_matches_analytic_integral():
    # τ = A sin(ωt), q̇ = B sin(ωt): E(T) = A B (T/2 − sin(2ωT)/(4ω)).
    a, b, w, dt = 3.0, 2.0, 2.0, 1e-3
    t = np.arange(0, 5.0 + dt / 2, dt)
    tau, qd = a * np.sin(w * t), b * np.sin(w * t)
    e = cumulative_energy(tau, qd, dt)[:, 0]
    analytic = a * b * (t / 2 - np.sin(2 * w * t) / (4 * w))
    assert np.max(np.abs(e - analytic)) < 1e-5
    integ = EnergyIntegrator(1)
    for k in range(len(t)):
        total = integ.update(np.array([tau[k]]), np.array([qd[k]]), dt if k else 0.0)
    assert total == pytest.approx(e[-1], abs=1e-12)


def test_energy_total_is_sum_of_joints_and_rejects_nan():
    integ = EnergyIntegrator(4)
    integ.update(np.ones(4), np.arange(4.0), 0.0)
    integ.update(np.ones(4), np.arange(4.0), 0.5)
    assert integ.per_joint == pytest.approx(0.5 * np.arange(4.0))
    assert integ.total == pytest.approx(3.0)
    with pytest.raises(ValueError, match="non-finite"):
        integ.update(np.array([np.nan, 0, 0, 0]), np.zeros(4), 0.1)


def test_moving_average_and_delay_line():
    ma = MovingAverage(3)
    assert [ma.update(x) for x in (3, 6, 9, 12)] == pytest.approx([3, 4.5, 6, 9])
    dl = DelayLine(2, initial=0.0)
    assert [dl.push(x) for x in (1, 2, 3, 4)] == [0.0, 0.0, 1.0, 2.0]


def test_step_detector_flags_rises_faster_than_threshold_only():
    det = StepDetector(delay_s=0.05, threshold_j=0.01, dt=0.01)
    det.reset(0.0)
    for _ in range(10):
        det.update(1.0 * 0)  # flat
    assert not det.detected
    det.update(0.02)  # +0.02 J within τ_E
    assert det.detected
    for _ in range(6):
        det.update(0.02)  # held: the delayed sample catches up
    assert not det.detected
    det.update(-1.0)  # a fall is no step in eq. (13)
    assert not det.detected


def test_delay_line_interpolates_fractional_lags():
    dl = DelayLine(4)
    dl.extend([0.0, 1.0, 2.0, 4.0, 8.0])
    assert dl.at_lag(0) == 8.0 and dl.at_lag(1) == 4.0 and dl.at_lag(1.5) == 3.0 and dl.at_lag(4) == 0.0
    assert dl.at_lag(9) == 0.0  # capped at the line's delay


def test_phase_locked_detector_spans_one_gait_cycle():
    """τ_E = 2π/ω: a periodic exchange at the gait's frequency cancels; a slower gait looks further back."""
    dt, omega = 0.005, 2.0  # a cycle of π s, 628.3 samples
    det = StepDetector(delay_s=0.05, threshold_j=0.5, dt=dt, cycles=1.0)
    t = np.arange(4000) * dt
    det.update_block(3.0 * np.sin(omega * t))
    assert abs(det.jump_at(omega)) < 1e-3 and not det.detected_at(omega)
    fixed = StepDetector(delay_s=0.5, threshold_j=0.5, dt=dt)
    fixed.update_block(3.0 * np.sin(omega * t))
    assert abs(fixed.jump) > 0.5  # a fixed window shorter than the cycle sees the exchange
    ramp = StepDetector(delay_s=0.05, threshold_j=0.5, dt=dt, cycles=1.0)
    ramp.update_block(t)  # E = t: the jump is the lag itself
    assert ramp.jump_at(2.0) == pytest.approx(np.pi, abs=1e-9)
    assert ramp.jump_at(1.0) == pytest.approx(2 * np.pi, abs=1e-9)
    assert ramp.jump_at(0.01) == pytest.approx(2 * np.pi / StepDetector.OMEGA_FLOOR, abs=1e-6)
    with pytest.raises(ValueError, match="jump_at"):
        _ = ramp.jump


def test_reward_terms_sum_to_reward_and_each_term_acts():
    cfg = RewardConfig()
    base = dict(energy=10.0, energy_avg=10.0, omega=1.8, omega_avg=1.8, omega_ddot=0.0, rho=36.6, energy_jump=0.0)
    terms = reward_terms(**base, cfg=cfg)
    assert set(terms) == set(TERM_NAMES) and total_reward(terms) == 0.0
    cases = {
        "energy_deviation": dict(energy=30.0),
        "frequency_deviation": dict(omega_avg=1.5),
        "frequency_acceleration": dict(omega_ddot=3.0),
        "safety": dict(omega=2.9, omega_avg=2.9),
        "interaction_jump": dict(energy_jump=1.0),
    }
    for name, change in cases.items():
        t = reward_terms(**{**base, **change}, cfg=cfg)
        assert t[name] < 0 and all(v == 0 for k, v in t.items() if k != name), name
        assert total_reward(t) == pytest.approx(sum(t.values()))
    t = reward_terms(**{**base, "energy": 30.0, "omega_avg": 1.5}, cfg=cfg)
    assert t["energy_deviation"] == pytest.approx(-cfg.k_energy * 400)
    assert t["frequency_deviation"] == pytest.approx(-cfg.k_omega * 0.09)
    assert reward_terms(**{**base, "rho": 10.0}, cfg=cfg)["safety"] == -cfg.safety_penalty
    # Resistance (a falling E) is an interaction by default; eq. (13) as printed counts pushes only.
    assert reward_terms(**{**base, "energy_jump": -1.0}, cfg=cfg)["interaction_jump"] == -cfg.jump_penalty
    signed = RewardConfig(jump_detector="signed")
    assert reward_terms(**{**base, "energy_jump": -1.0}, cfg=signed)["interaction_jump"] == 0.0
    assert reward_terms(**{**base, "energy_jump": 1.0}, cfg=signed)["interaction_jump"] == -signed.jump_penalty


def test_interaction_following_credits_moving_the_way_the_detected_interaction_points():
    cfg = RewardConfig(k_follow=10.0, jump_threshold_j=1.0)
    base = dict(energy=10.0, energy_avg=10.0, omega=1.8, omega_avg=1.8, omega_ddot=0.0, rho=36.6)

    def follow(jump, step, c=cfg):
        return reward_terms(**base, energy_jump=jump, cfg=c, omega_step=step)["interaction_following"]

    assert follow(2.0, 0.05) == pytest.approx(0.5)     # a push, and the gait speeds up: credit
    assert follow(-2.0, -0.05) == pytest.approx(0.5)   # resistance, and it slows down: credit
    assert follow(2.0, -0.05) == pytest.approx(-0.5)   # a push, and it slows down: debit
    assert follow(-2.0, 0.05) == pytest.approx(-0.5)
    assert follow(0.5, 0.05) == 0.0                    # below ε_E: no interaction detected
    assert follow(2.0, 0.05, RewardConfig(jump_threshold_j=1.0)) == 0.0  # the paper's reward: K_F = 0
    graded = replace(cfg, jump_detector="graded")      # the sign, not the graded size, sets the direction
    assert follow(5.0, 0.05, graded) == pytest.approx(0.5)
    t = reward_terms(**base, energy_jump=2.0, cfg=cfg, omega_step=0.05)
    assert total_reward(t) == pytest.approx(t["interaction_jump"] + t["interaction_following"])
    tracking = replace(cfg, kind="tracking")
    assert reward_terms(**base, energy_jump=2.0, cfg=tracking, omega_step=0.05,
                        omega_desired=1.8)["interaction_following"] == 0.0
    with pytest.raises(ConfigError, match="k_follow"):
        RewardConfig(k_follow=-1.0)


def test_reward_config_validation():
    with pytest.raises(ConfigError, match="omega_min"):
        RewardConfig(omega_min=3.0)
    with pytest.raises(ConfigError, match="k_energy"):
        RewardConfig(k_energy=-1)
    with pytest.raises(ConfigError, match="jump_detector"):
        RewardConfig(jump_detector="both")


def test_time_to_band_requires_a_one_second_dwell():
    t = np.arange(0, 20.01, 0.1)
    wd = np.where(t < 10, 2.0, 1.5)
    w = np.full_like(t, 1.0)
    w[(t >= 2.0) & (t < 2.5)] = 2.0  # a brief visit: does not count
    w[(t >= 4.0) & (t < 10)] = 2.01  # enters at 4.0 s and stays
    w[t >= 17.3] = 1.5
    res = metrics.time_to_band(t, w, wd, band=0.05, segment_starts=[0.0, 10.0])
    assert res[0] == pytest.approx(4.0)
    assert res[1] == pytest.approx(7.3)
    assert metrics.time_to_band(t, np.zeros_like(t), wd, 0.05, [0.0, 10.0]) == [None, None]


def test_steady_iae_and_amplification():
    t = np.arange(0, 30.001, 0.1)
    w = np.full_like(t, 2.0)
    wd = np.full_like(t, 1.9)
    assert metrics.integral_abs_error(t, w, wd) == pytest.approx(0.1 * (3 + 2 + 3))
    # the error beyond a band: 0.1 rad/s off with a 0.04 band leaves 0.06 rad/s, none with a 0.2 band
    assert metrics.integral_abs_error(t, w, wd, dead_zone=0.04) == pytest.approx(0.06 * (3 + 2 + 3))
    assert metrics.integral_abs_error(t, w, wd, dead_zone=0.2) == 0.0
    m = metrics.frequency_metrics(t, np.where(t < 10.05, 2.2, 1.9), [2.0, 2.0, 2.0], 10.0, band=0.15)
    assert m["steady_iae"] == pytest.approx(0.2 * 3 + 0.1 * 5)
    assert m["steady_iae_outside_band"] == pytest.approx(0.05 * 3)  # only the first window's 0.2 exceeds 0.15
    assert metrics.amplification(np.array([0.0, 2.0, 4.0]), np.array([5.0, 8.0, 16.0])) == pytest.approx(4.0)
    assert metrics.amplification(np.zeros(3), np.ones(3)) is None
    assert metrics.interaction_jumps(np.array([0, 1, 1, 0, 1, 0, 0, 1])) == 3


def test_effort_work_peak_tracking_and_success_metrics():
    t = np.linspace(0.0, 2.0, 201)
    act = np.stack([np.full_like(t, 0.5), np.zeros_like(t)], axis=1)
    assert metrics.user_effort(t, act) == pytest.approx(0.25 * 2.0)
    power = np.stack([np.sin(np.pi * t), -np.sin(np.pi * t)], axis=1)  # one joint gives, one takes
    assert metrics.absolute_work(t, power) == pytest.approx(2 * 2 * 2 / np.pi, rel=1e-3)
    assert metrics.peak_abs(np.array([[1.0, -3.0], [2.0, 0.5]])) == 3.0
    ref = np.zeros((3, 2))
    act_q = np.radians(np.array([[1.0, -2.0], [0.0, 0.0], [2.0, 1.0]]))
    err = metrics.tracking_error_deg(ref, act_q)
    assert err["max_deg"] == pytest.approx(2.0) and err["rms_deg"] == pytest.approx(np.sqrt(10 / 6))
    assert metrics.success([1.0, 2.0, 0.0]) and not metrics.success([1.0, None]) and not metrics.success([])


def test_constant_acceleration_filter_differentiates_a_sinusoid():
    from exo_hri_bench.estimation.filters import ConstantAccelerationFilter

    dt, w = 0.005, 2 * np.pi * 0.8
    f = ConstantAccelerationFilter(2, dt, jerk_psd=2e4, measurement_var=1e-10)
    t = np.arange(0, 4, dt)
    for tk in t:
        x = f.update(np.array([np.sin(w * tk), 2.0 * np.sin(w * tk)]))
    T = t[-1]
    assert x[1] == pytest.approx([w * np.cos(w * T), 2 * w * np.cos(w * T)], abs=0.02 * w)
    assert x[2] == pytest.approx([-w * w * np.sin(w * T), -2 * w * w * np.sin(w * T)], abs=0.1 * w * w)
    with pytest.raises(ValueError):
        ConstantAccelerationFilter(1, 0.0, 1.0, 1.0)


def test_the_privileged_tracking_reward_reads_the_desired_frequency():
    from exo_hri_bench.envs.paper import PaperEnv
    from exo_hri_bench.icpg.rewards import TERM_NAMES, RewardConfig, reward_terms, total_reward

    cfg = RewardConfig(kind="tracking", k_tracking=2.0)
    assert cfg.privileged and not RewardConfig().privileged
    terms = reward_terms(50.0, 0.0, 1.8, 1.5, 3.0, 36.6, 9.0, cfg, omega_desired=2.1)
    assert terms["tracking"] == pytest.approx(-2.0 * 0.3**2)
    assert all(terms[n] == 0.0 for n in TERM_NAMES if n != "tracking")  # only safety may join it
    with pytest.raises(ValueError, match="omega_desired"):
        reward_terms(0.0, 0.0, 1.8, 1.5, 0.0, 36.6, 0.0, cfg)
    assert reward_terms(50.0, 0.0, 1.8, 1.5, 3.0, 36.6, 9.0, RewardConfig(), 2.1)["tracking"] == 0.0
    env = PaperEnv("weak", reward=cfg)
    env.reset(seed=0)
    obs, r, _, _, info = env.step(np.array([0.2], np.float32))
    assert r == pytest.approx(-2.0 * (info["omega"] - info["omega_desired"]) ** 2 + info["reward_safety"])
    assert r == pytest.approx(total_reward({n: info[f"reward_{n}"] for n in TERM_NAMES}))


def test_the_physics_tasks_pass_the_desired_frequency_only_to_the_tracking_reward():
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.icpg.rewards import RewardConfig

    env = IndegoEnv("weak_muscle", reward=RewardConfig(kind="tracking"))
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([0.1], np.float32))
    assert r == pytest.approx(-(info["omega"] - info["omega_desired"]) ** 2 + info["reward_safety"])
    assert info["reward_interaction_jump"] == 0.0 and info["reward_tracking"] < 0.0


def test_the_graded_interaction_term_weighs_each_interaction_by_its_size():
    from exo_hri_bench.validation import ConfigError

    cfg = RewardConfig(jump_detector="graded", jump_threshold_j=2.5, jump_penalty=2.0)
    term = [reward_terms(1.0, 1.0, 2.0, 2.0, 0.0, 40.0, jump, cfg)["interaction_jump"] for jump in (0.5, -5.0, 10.0)]
    assert term == [-2.0 * 0.5 / 2.5, -2.0 * 5.0 / 2.5, -2.0 * 10.0 / 2.5]  # resisting counts as pushing does
    binary = RewardConfig(jump_threshold_j=2.5, jump_penalty=2.0)
    assert reward_terms(1.0, 1.0, 2.0, 2.0, 0.0, 40.0, 10.0, binary)["interaction_jump"] == -2.0
    with pytest.raises(ConfigError, match="graded"):
        RewardConfig(jump_detector="graded", jump_threshold_j=0.0)


def test_the_physics_env_computes_interaction_following_as_the_reduced_one_does():
    """A physics task that sets K_F (none ships one) gets R_F from the same function: same
    observations as without it, and a reward larger by K_F · s · Δω, step for step."""
    from exo_hri_bench.envs.indego import IndegoEnv

    base = IndegoEnv("strong_muscle")
    cfg = replace(base.reward_config, k_follow=10.0)
    follow = base.with_reward(cfg)
    (o0, i0), (o1, _) = base.reset(seed=4), follow.reset(seed=4)
    omega, credited = i0["omega"], 0
    for k in range(60):  # past a gait cycle: the one-cycle detector fires on the strong user's pushes
        a = np.array([0.5 * np.sin(0.2 * k)], np.float32)
        o0, r0, _, _, i0 = base.step(a)
        o1, r1, _, _, i1 = follow.step(a)
        assert np.array_equal(o0, o1)
        j = i1["energy_jump"]
        want = 10.0 * (np.sign(j) if abs(j) > cfg.jump_threshold_j else 0.0) * (i1["omega"] - omega)
        assert i1["reward_interaction_following"] == pytest.approx(want, abs=1e-12)
        assert r1 == pytest.approx(r0 + want, abs=1e-9)
        credited += want != 0.0
        omega = i1["omega"]
    assert credited > 5
    base.close()
    follow.close()


def _time_to_band_by_sample(t, omega, omega_d, band, segment_starts, hold_s=1.0):
    """The rule stated sample by sample (the test's oracle of metrics.time_to_band)."""
    t, inside = np.asarray(t, float), metrics.in_band(omega, omega_d, band)
    bounds, out, eps = list(segment_starts) + [np.inf], [], 1e-9
    for start, end in zip(bounds[:-1], bounds[1:], strict=True):
        result = entry = None
        for k in np.flatnonzero((t >= start - eps) & (t < end - eps)):
            if inside[k]:
                entry = t[k] if entry is None else entry
                if t[k] - entry >= hold_s - eps:
                    result = float(entry - start)
                    break
            else:
                entry = None
        out.append(result)
    return out


def test_time_to_band_equals_its_sample_by_sample_statement():
    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(0, 400))
        t = np.arange(1, n + 1) * 0.05
        omega = 1.8 + np.cumsum(rng.normal(0, 0.03, n))
        schedule = rng.uniform(1.6, 2.0, 3)
        starts = [0.0, float(rng.uniform(1, 8)), float(rng.uniform(9, 15))]
        omega_d = schedule[np.searchsorted(starts, t, side="right") - 1] if n else np.empty(0)
        band, hold = float(rng.uniform(0.02, 0.2)), float(rng.choice([0.0, 0.5, 1.0]))
        assert metrics.time_to_band(t, omega, omega_d, band, starts, hold) == \
            _time_to_band_by_sample(t, omega, omega_d, band, starts, hold)
