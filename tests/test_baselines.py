"""Baselines: TD3 save/load round trip, fixed-gain tuning picks by reward, ACPG is E_eff = E."""

import numpy as np
import pytest

from baselines.acpg import ACPGAgent
from baselines.fixed_gain import FixedGainAgent
from baselines.td3 import TD3Agent, TD3Config
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.validation import ConfigError


def test_td3_save_load_gives_identical_actions(tmp_path):
    agent = TD3Agent(TD3Config(seed=3, learning_starts=20, batch_size=16)).train(lambda: PaperEnv("strong"), 60)
    agent.save(tmp_path / "td3")
    loaded = TD3Agent.load(tmp_path / "td3")
    obs = np.array([[0.0, 0.0, 1.5, 1.5], [80.0, 40.0, 2.1, 1.8]], np.float32)
    for o in obs:
        assert np.array_equal(agent.act(o), loaded.act(o))
    assert loaded.config == agent.config
    with pytest.raises(RuntimeError, match="before train"):
        TD3Agent().act(obs[0])
    with pytest.raises(ConfigError, match="gamma"):
        TD3Config(gamma=1.5)


def test_fixed_gain_picks_the_best_return_on_training_episodes():
    agent = FixedGainAgent().train(lambda: PaperEnv("weak"), episodes=1, gains=(1.0, 30.0))
    assert agent.gain == max(agent.tuning, key=agent.tuning.get) == 30.0
    with pytest.raises(ValueError, match="gain"):
        FixedGainAgent(gain=0.0)


def test_acpg_passes_the_users_energy_through():
    env = PaperEnv("strong")
    act = ACPGAgent(env).act
    assert act(np.array([50.0, 0, 1.5, 1.5], np.float32)) * env.e_eff_max_j == pytest.approx(50.0)
    gain_env = PaperEnv("strong", action_mode="gain")
    assert ACPGAgent(gain_env).act(np.zeros(4, np.float32))[0] == 0.0  # gain_max ** 0 = 1
