"""Contract tests over every registered physics task (as dm_control's suite_test does), through both the
dm_control loader and the Gymnasium ids."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import exo_hri_bench  # noqa: F401  (registers the ids)
from exo_hri_bench import suite
from exo_hri_bench.envs.registration import INDEGO_IDS
from exo_hri_bench.icpg.rewards import TERM_NAMES

TASKS = [t for _, t in suite.ALL_TASKS]


def _rollout(env, seed: int, n: int, action_seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards)


def test_every_task_has_a_gymnasium_id_and_a_benchmark_tag():
    assert sorted(INDEGO_IDS) == sorted(TASKS)
    assert set(suite.BENCHMARK_TASKS) <= set(suite.ALL_TASKS)
    with pytest.raises(ValueError, match="valid"):
        suite.load("indego", "walk")
    with pytest.raises(ValueError, match="valid"):
        suite.load("cheetah", "run")


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_dm_control_specs_match_and_observations_are_finite(task):
    env = suite.load("indego", task, task_kwargs={"random": 0, "observation_mode": "extended"})
    ts = env.reset()
    spec = env.observation_spec()
    assert set(spec) == set(ts.observation)
    a_spec = env.action_spec()
    assert a_spec.shape == (1,) and a_spec.minimum == -1 and a_spec.maximum == 1
    for _ in range(3):
        prev = {k: v.copy() for k, v in ts.observation.items()}
        ts = env.step(np.array([0.1]))
        for k, v in ts.observation.items():
            assert v.shape == spec[k].shape and v.dtype == spec[k].dtype
            assert np.all(np.isfinite(v)), k
            assert not np.shares_memory(v, prev[k])  # consecutive observations don't alias
        assert np.isfinite(ts.reward)


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_gymnasium_contract(task):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(INDEGO_IDS[task])
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    obs, r, term, trunc, info = env.step(np.array([0.3], np.float32))
    assert not term
    terms = [info[f"reward_{k}"] for k in TERM_NAMES]
    assert r == pytest.approx(sum(terms), abs=1e-12) and all(t <= 0 for t in terms)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan], np.float32))
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_same_seed_same_rollout_bit_for_bit_and_other_seeds_differ(task):
    env = gym.make(INDEGO_IDS[task]).unwrapped
    o1, r1 = _rollout(env, seed=5, n=15)
    o2, r2 = _rollout(env, seed=5, n=15)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = _rollout(env, seed=6, n=15)
    assert not np.array_equal(o1, o3)


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_a_full_episode_of_random_actions_has_no_warning_no_fall_and_metrics(task):
    env = gym.make(INDEGO_IDS[task]).unwrapped
    _, first = env.reset(seed=2)
    rng = np.random.default_rng(2)
    physics = env.physics
    standing = env.profile.body.hip_height_m
    low = np.inf
    steps, trunc = 0, False
    while not trunc:
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        low = min(low, physics.pelvis_height())
        steps += 1
    lengths = np.broadcast_to(first["segment_s"], (env.task_spec.n_segments,))
    assert steps == round(float(np.sum(lengths)) / 0.1) <= env.max_episode_steps  # this episode's drawn length
    assert info["physics_error"] is None
    assert 0.0 <= info["episode_metrics"]["wearer"]["score"] <= 100.0
    assert int(physics.data.warning.number.sum()) == 0
    assert low > 0.8 * standing  # the harness keeps the pelvis up: no fall
    m = info["episode_metrics"]
    assert len(m["time_to_band_s"]) == env.task_spec.n_segments
    for key in ("steady_iae", "user_effort_activation", "user_effort_work_j", "peak_interaction_torque_nm",
                "smoothness_rms_omega_ddot"):
        assert np.isfinite(m[key]) and m[key] >= 0, key


def test_pickling_keeps_arguments_and_generator():
    env = gym.make("ExoHRI/Indego-WeakMuscle-v4", observation_mode="extended").unwrapped
    o1, r1 = _rollout(env, seed=9, n=5)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.observation_space == env.observation_space
    o2, r2 = _rollout(clone, seed=9, n=5)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_vector_envs(task):
    from stable_baselines3.common.env_util import make_vec_env

    env_id = INDEGO_IDS[task]
    for vec in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        envs = vec([lambda: gym.make(env_id)] * 2)
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (2, 4)
        obs, r, term, trunc, _ = envs.step(np.zeros((2, 1), np.float32))
        assert np.all(np.isfinite(obs)) and r.shape == (2,)
        envs.close()
    venv = make_vec_env(env_id, n_envs=2, seed=0)
    obs = venv.reset()
    obs, r, done, _ = venv.step(np.zeros((2, 1), np.float32))
    assert obs.shape == (2, 4) and np.all(np.isfinite(obs))
    venv.close()


def test_rendering_gives_frames():
    env = gym.make("ExoHRI/Indego-WeakMuscle-v4", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # a scene, not a blank
    env.close()


@pytest.mark.parametrize("kwargs, field", [
    ({"e_eff_max_j": -1.0}, "e_eff_max_j"), ({"gain_max": 1.0}, "gain_max"), ({"split": "dev"}, "split"),
    ({"action_mode": "torque"}, "action_mode"), ({"observation_mode": "pixels"}, "observation_mode"),
    ({"user_index": 0}, "user_index"),
])
def test_invalid_task_arguments_name_the_argument(kwargs, field):
    from exo_hri_bench.validation import ConfigError

    with pytest.raises(ConfigError, match=field):
        gym.make("ExoHRI/Indego-WeakMuscle-v4", **kwargs)


@pytest.mark.slow
def test_held_out_users_by_index_and_bad_indices():
    from exo_hri_bench.validation import ConfigError

    env = gym.make("ExoHRI/Indego-Cohort-Test-v3").unwrapped
    _, info = env.reset(seed=0, options={"user_index": 5})
    band = info["user"].pop("band_rad_s")  # the band is drawn per episode on a ranking task
    assert 0.03 <= band <= 0.08 and band == env.episode.band
    assert info["user"] == {k: v for k, v in env.task_spec.heldout_users[5].to_dict().items() if k != "band_rad_s"}
    with pytest.raises(ConfigError, match="user_index"):
        env.reset(seed=0, options={"user_index": 8})
    with pytest.raises(ConfigError, match="split='test'"):
        gym.make("ExoHRI/Indego-Cohort-v3").unwrapped.reset(seed=0, options={"user_index": 0})


def test_dm_control_env_refuses_bad_actions_before_anything_changes():
    env = suite.load("indego", "weak_muscle", task_kwargs={"random": 0})
    env.reset()
    t0 = env.task.episode.time_s
    with pytest.raises(ValueError, match="NaN"):
        env.step([np.nan])
    with pytest.raises(ValueError, match="shape"):
        env.step([0.1, 0.2])
    assert env.task.episode.time_s == t0  # no period ran
    env.step([5.0])  # clipped to the box, not refused
    assert env.task.episode.e_eff == pytest.approx(env.task.e_eff_max_j)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["paper", "extended"])
def test_gymnasium_steps_equal_the_dm_control_env_bit_for_bit(mode):
    """The two adapters of one episode agree: the Gymnasium env's observations are the dm_control
    env's, flattened to float32 and clipped; the same rewards and end; a step after the end is refused."""
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.suite.indego import OBSERVATION_KEYS

    gym_env = IndegoEnv("weak_muscle", split="test", observation_mode=mode)
    twin = suite.load("indego", "weak_muscle", task_kwargs={"split": "test", "observation_mode": mode, "random": 5})
    obs, _ = gym_env.reset(seed=5)  # (gymnasium seeds the generator numpy.random.default_rng(5) would)
    ts = twin.reset()
    keys = [k for k, _ in OBSERVATION_KEYS[mode]]

    def flat(observation):
        joined = np.concatenate([observation[k] for k in keys]).astype(np.float32)
        return np.clip(joined, gym_env.observation_space.low, gym_env.observation_space.high)

    np.testing.assert_array_equal(obs, flat(ts.observation))
    rng = np.random.default_rng(0)
    steps = 0
    for _ in range(gym_env.max_episode_steps + 1):  # (one more than the end, which must come first)
        a = rng.uniform(-1, 1, size=1).astype(np.float32)
        steps += 1
        obs, r, term, trunc, info = gym_env.step(a)
        ts = twin.step(a)
        np.testing.assert_array_equal(obs, flat(ts.observation))
        assert r == ts.reward and trunc == ts.last() and not term
        if trunc:
            break
    assert trunc and steps == gym_env.max_episode_steps
    with pytest.raises(RuntimeError, match="reset"):
        gym_env.step(np.zeros(1, np.float32))
