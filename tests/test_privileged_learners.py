"""Privileged diagnostic learners: an env with another reward is the same episode, a learner trains
on the reward and sees the observation it is given, and what reads hidden state is marked and kept
off a device."""

import numpy as np
import pytest

from baselines.acpg import ACPGAgent
from baselines.registry import make_agent
from baselines.sb3_agents import TRACKING_K, PPOAgent
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.validation import ConfigError

TRACKING = RewardConfig(kind="tracking", k_tracking=TRACKING_K)


def _episode(env, steps, seed=7):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for k in range(steps):
        obs, reward, _, _, info = env.step(np.array([np.sin(0.3 * k)], np.float32))
        out.append((obs, reward, info))
    return out


@pytest.mark.parametrize("make", [lambda: PaperEnv("strong"),
                                  lambda: __import__("exo_hri_bench.envs.indego", fromlist=["IndegoEnv"]).IndegoEnv(
                                      "strong_muscle")], ids=["paper", "indego"])
def test_with_reward_changes_the_reward_and_nothing_else(make):
    env = make()
    tracked = env.with_reward(TRACKING)
    assert tracked.reward_config == TRACKING and env.reward_config.kind == "icpg"  # the original is untouched
    a, b = _episode(env, 12), _episode(tracked, 12)
    for (oa, _ra, ia), (ob, rb, ib) in zip(a[1:], b[1:], strict=True):
        assert np.array_equal(oa, ob) and ia["omega"] == ib["omega"]
        assert rb == pytest.approx(-TRACKING_K * (ib["omega"] - ib["omega_desired"]) ** 2 + ib["reward_safety"])
    assert any(ra != rb for (_, ra, _), (_, rb, _) in zip(a[1:], b[1:], strict=True))
    with pytest.raises(ConfigError, match="with_reward"):
        env.with_reward({"kind": "tracking"})
    env.close(), tracked.close()


def test_a_learner_trains_on_the_reward_it_is_given():
    def training_reward_of(agent):
        return agent._model.get_env().venv.envs[0].unwrapped.reward_config

    task = PPOAgent(n_steps=64, n_epochs=1).train(lambda: PaperEnv("strong"), 64)
    tracking = PPOAgent(n_steps=64, n_epochs=1, training_reward="tracking").train(lambda: PaperEnv("strong"), 64)
    assert training_reward_of(task) == RewardConfig() and not task.privileged
    assert training_reward_of(tracking).kind == "tracking" and training_reward_of(tracking).k_tracking == TRACKING_K
    assert tracking.privileged
    # PPO's rollout holds the rewards it trained on: the first, while ω is still near ω_ss, is the
    # tracking reward's −K (ω_ss − ω_d)², which the task's reward is nowhere near
    env = PaperEnv("strong")
    first = -TRACKING_K * (env.icpg_params.omega_ss - env.desired_frequency(0)) ** 2
    assert tracking._model.rollout_buffer.rewards[0, 0] == pytest.approx(first, rel=0.05)
    assert abs(task._model.rollout_buffer.rewards[0, 0]) < 0.1 * abs(first)


def test_a_learner_that_sees_the_desired_gait_needs_it_and_starts_at_the_acpg(tmp_path):
    agent = make_agent("ppo_sees_desired", n_steps=64, n_epochs=1).train(lambda: PaperEnv("strong"), 0)
    assert agent.privileged and agent._model.observation_space.shape == (5,)
    obs = np.array([80.0, 40.0, 2.1, 1.8], np.float32)
    info = {"omega_desired": 2.3, "omega": 2.1}
    acpg = ACPGAgent(PaperEnv("strong"))
    np.testing.assert_allclose(agent.act(obs, info), acpg.act(obs), rtol=0, atol=1e-6)  # zero output layer
    with pytest.raises(ValueError, match="omega_desired"):
        agent.act(obs)
    trained = make_agent("ppo_sees_desired", n_steps=64, n_epochs=1).train(lambda: PaperEnv("strong"), 64)
    trained.save(tmp_path / "p")
    loaded = type(trained).load(tmp_path / "p")
    assert loaded.observe_desired and loaded.training_reward == "tracking" and loaded.privileged
    for gap in (-0.4, 0.0, 0.4):
        seen = {"omega_desired": 2.1 + gap, "omega": 2.1}
        assert np.array_equal(loaded.act(obs, seen), trained.act(obs, seen))


def test_privilege_is_marked_validated_and_kept_off_a_device(tmp_path):
    assert make_agent("ppo_tracking").privileged and make_agent("ppo_sees_desired").privileged
    assert not make_agent("ppo").privileged and not make_agent("td3").privileged
    assert make_agent("td3", training_reward="tracking").privileged
    for bad in ({"training_reward": "score"}, {"training_reward": None}, {"observe_desired": "yes"}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            PPOAgent(**bad)
    from exo_hri_bench.deploy.validate import validate

    with pytest.raises(ValueError, match="privileged"):
        validate("oracle", "weak_muscle", tmp_path / "report")
    assert not (tmp_path / "report" / "report.json").exists()


@pytest.mark.slow
def test_a_privileged_learners_leaderboard_cell_is_a_bound_and_its_saved_agent_is_refused(tmp_path):
    from exo_hri_bench.deploy.validate import validate
    from exo_hri_bench.leaderboard.cells import Cell, run_cell

    res = run_cell(Cell("ppo_tracking", "strong_muscle", seed=0, budget_steps=64, eval_episodes=1), str(tmp_path))
    assert res["status"] == "ok", res.get("traceback")
    assert res["privileged"] is True and len(res["episodes"]) == 1
    with pytest.raises(ValueError, match="ppo_tracking .*is privileged"):
        validate(res["saved_agent"], "strong_muscle", tmp_path / "report")
