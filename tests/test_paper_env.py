"""Contract tests of the reduced paper envs (ExoHRI/PaperWeak-v1, its v0, ExoHRI/PaperStrong-v0)."""

import json
import pickle

import gymnasium as gym
import numpy as np
import pytest

import exo_hri_bench  # noqa: F401  (registers the ids)
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.icpg.rewards import TERM_NAMES
from exo_hri_bench.specs.scenarios import load_paper_scenario, parse_paper_scenario
from exo_hri_bench.validation import ConfigError

IDS = ["ExoHRI/PaperWeak-v1", "ExoHRI/PaperWeak-v0", "ExoHRI/PaperStrong-v0"]


def _rollout(env, seed, n=None, policy=None):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(0)
    for _ in range(n or env.unwrapped.max_episode_steps):
        a = policy(obs) if policy else rng.uniform(-1, 1, 1).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        if term or trunc:
            break
    return np.array(out), info


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(PaperEnv(env.unwrapped.scenario), warn=True)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout_different_seed_differs(env_id):
    a, _ = _rollout(gym.make(env_id), seed=5, n=120)
    b, _ = _rollout(gym.make(env_id), seed=5, n=120)
    c, _ = _rollout(gym.make(env_id), seed=6, n=120)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(np.isfinite(a))


@pytest.mark.parametrize("env_id", IDS)
def test_episode_is_300_steps_with_metrics_and_reward_terms(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    total_steps, last = 0, None
    while True:
        obs2, r, term, trunc, info = env.step(env.action_space.sample())
        assert obs2 is not obs and not np.shares_memory(obs2, obs)
        assert r == pytest.approx(sum(info[f"reward_{n}"] for n in TERM_NAMES), abs=1e-12)
        obs, total_steps, last = obs2, total_steps + 1, info
        if term or trunc:
            break
    assert total_steps == 300 and trunc and not term
    m = last["episode_metrics"]
    assert len(m["time_to_band_s"]) == 3 and np.isfinite(m["steady_iae"])


def test_nan_action_raises_and_out_of_range_is_clipped():
    env = PaperEnv("weak")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="inf"):
        env.step(np.array([np.inf], np.float32))
    _, _, _, _, info_big = env.step(np.array([7.0], np.float32))
    assert info_big["e_eff"] == pytest.approx(env.e_eff_max_j)


def test_pickles_and_resumes_identically():
    env = PaperEnv("strong")
    env.reset(seed=3)
    for _ in range(20):
        env.step(np.array([0.2], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.array([0.1], np.float32))[0]
    b = clone.step(np.array([0.1], np.float32))[0]
    assert np.array_equal(a, b)


def test_weak_user_alone_cannot_reach_band_but_amplified_energy_can():
    """The weak scenario's definition (scenarios.py), checked on the dynamics."""
    env = PaperEnv("weak", "test")
    _, info = _rollout(env, seed=1, policy=lambda o: env.action_for_energy(float(o[0])))
    assert info["episode_metrics"]["time_to_band_s"] == [None, None, None]
    # A constant gain of 40 is enough for the first segment: the scenario is solvable.
    gain = PaperEnv("weak", "test", action_mode="gain")
    _, info = _rollout(gain, seed=1, policy=lambda o: np.array([np.log(40) / np.log(gain.gain_max)], np.float32))
    assert info["episode_metrics"]["time_to_band_s"][0] is not None


def test_user_pushes_below_band_and_resists_above():
    env = PaperEnv("strong", "test")  # first desired frequency 1.8 rad/s
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(env.action_for_energy(0.0))  # ω stays at Ω = 1.5 < 1.8 − 0.15
    assert info["energy"] > 0
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(env.action_for_energy(100.0))  # ω → 2.22 > 1.95
    assert info["energy"] < 0


def test_scenario_files_load_and_bad_files_name_the_field():
    s = load_paper_scenario("weak")
    assert s.band_rad_s == 0.05 and s.train_schedule_rad_s == (2.0, 1.7, 2.0)
    assert s.test_schedule_rad_s == (1.7, 2.0, 1.8)
    st = load_paper_scenario("strong")
    assert st.band_rad_s == 0.15 and st.test_schedule_rad_s == (1.8, 2.3, 1.7)
    good = json.loads(json.dumps({**s.__dict__, "user": s.user.__dict__,
                                  "train_schedule_rad_s": list(s.train_schedule_rad_s),
                                  "test_schedule_rad_s": list(s.test_schedule_rad_s)}))
    for mutate, field in [
        (lambda d: d.update(band_rad_s=0.0), "band_rad_s"),
        (lambda d: d.update(train_schedule_rad_s=[]), "train_schedule_rad_s"),
        (lambda d: d["user"].update(pulse_energy_j=-1), "pulse_energy_j"),
        (lambda d: d.update(bandd=0.1), "bandd"),
        (lambda d: d.update(reward={"k_folow": 1.0}), "k_folow"),
        (lambda d: d.update(reward={"k_follow": -1.0}), "k_follow"),
        (lambda d: d.update(reward=[1.0]), "reward must be a mapping"),
    ]:
        d = json.loads(json.dumps(good))
        mutate(d)
        with pytest.raises(ConfigError, match=field) as exc:
            parse_paper_scenario(json.dumps(d), source="tasks/paper/x.json")
        assert "tasks/paper/x.json" in str(exc.value)
    with pytest.raises(ConfigError, match="not valid JSON"):
        parse_paper_scenario("{oops", source="f.json")
    with pytest.raises(ConfigError, match="unknown paper scenario"):
        load_paper_scenario("medium")
    with pytest.raises(ConfigError, match="schedule"):
        PaperEnv("weak", schedule="validation")


def test_a_sample_at_a_change_of_desired_frequency_belongs_to_the_new_segment():
    """ω held at Ω = 1.5 rad/s is outside the first segment's band (1.4 ± 0.05) and inside the second's
    (1.5 ± 0.05) from the instant of the change: time to band 0 there, never in the first."""
    from exo_hri_bench.specs.scenarios import PaperScenario, PaperUser

    sc = PaperScenario("probe", PaperUser(pulse_energy_j=1.0), band_rad_s=0.05,
                       train_schedule_rad_s=(1.4, 1.5), test_schedule_rad_s=(1.4, 1.5))
    env = PaperEnv(sc)
    _, info = _rollout(env, seed=0, policy=lambda o: env.action_for_energy(0.0))
    assert info["episode_metrics"]["time_to_band_s"] == [None, 0.0]
    assert info["episode_metrics"]["success"] is False and info["episode_metrics"]["safety_violations"] == 0


def test_weak_v1_is_v0_plus_interaction_following_step_for_step():
    """PaperWeak-v1 differs from v0 by R_F = K_F · s · Δω alone: the same seed and actions give the
    same observations, and v1's reward is v0's plus K_F times the detected direction times ω's step."""
    v1, v0 = gym.make("ExoHRI/PaperWeak-v1").unwrapped, gym.make("ExoHRI/PaperWeak-v0").unwrapped
    assert v1.reward_config.k_follow == 10.0 and v0.reward_config.k_follow == 0.0
    assert load_paper_scenario("strong").reward_config().k_follow == 0.0
    eps = v1.reward_config.jump_threshold_j
    (o1, i1), (o0, _) = v1.reset(seed=3), v0.reset(seed=3)
    omega, credited = i1["omega"], 0
    for k in range(300):
        a = np.array([0.6 * np.sin(0.05 * k)], np.float32)  # E_eff swings: the gait moves both ways
        o1, r1, _, _, i1 = v1.step(a)
        o0, r0, _, _, _ = v0.step(a)
        assert np.array_equal(o1, o0)
        j = i1["energy_jump"]
        want = 10.0 * (np.sign(j) if abs(j) > eps else 0.0) * (i1["omega"] - omega)
        assert i1["reward_interaction_following"] == pytest.approx(want, abs=1e-12)
        assert r1 == pytest.approx(r0 + want, abs=1e-9)
        credited += want != 0.0
        omega = i1["omega"]
    assert credited > 50  # the term acted on much of the episode, not on a corner of it
