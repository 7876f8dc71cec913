"""Baselines: TD3 save/load round trip, fixed-gain tuning picks by reward, ACPG is E_eff = E."""

import numpy as np
import pytest

from baselines.acpg import ACPGAgent
from baselines.fixed_gain import FixedGainAgent
from baselines.td3 import TD3Agent, TD3Config
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.validation import ConfigError


@pytest.mark.slow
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


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["energy", "gain"])
def test_an_untrained_residual_learner_is_the_acpg_and_its_correction_is_bounded(mode):
    """The residual learners' output layer starts at 0, so before any gradient step the policy acts
    as the ACPG does, in either action mode; and a trained policy's E_eff stays within ±residual_j
    of the observed E (energy mode)."""
    from baselines.sb3_agents import PPOAgent, SACAgent

    obs = np.array([[0.0, 0.0, 1.5, 1.5], [80.0, 40.0, 2.1, 1.8], [-30.0, 5.0, 1.2, 1.3]], np.float32)
    acpg = ACPGAgent(PaperEnv("strong", action_mode=mode))
    for agent in (TD3Agent(TD3Config(seed=1, learning_starts=1000)), SACAgent(learning_starts=1000),
                  PPOAgent(n_steps=64, n_epochs=1)):
        untrained = agent.train(lambda: PaperEnv("strong", action_mode=mode), 10 if agent.name != "ppo" else 0)
        for o in obs:
            np.testing.assert_allclose(untrained.act(o), acpg.act(o), rtol=0, atol=1e-6, err_msg=agent.name)
    if mode == "energy":
        trained = TD3Agent(TD3Config(seed=3, learning_starts=20, batch_size=16, residual_j=10.0)).train(
            lambda: PaperEnv("strong"), 200)
        env = PaperEnv("strong")
        for o in obs:
            assert abs(float(trained.act(o)[0]) * env.e_eff_max_j - float(o[0])) <= 10.0 + 1e-4
        assert any(abs(float(trained.act(o)[0]) * env.e_eff_max_j - float(o[0])) > 1e-3 for o in obs)  # it moved
    for bad in (-1.0, float("nan"), True, "25"):
        with pytest.raises(ConfigError, match="residual_j"):
            SACAgent(residual_j=bad)


def test_a_damaged_saved_learner_is_refused_by_name(tmp_path):
    """Each file of a saved learner missing or damaged: a ValueError naming it, and no pickle anywhere."""
    import shutil

    agent = TD3Agent(TD3Config(seed=3, learning_starts=20, batch_size=16)).train(lambda: PaperEnv("strong"), 40)
    agent.save(tmp_path / "good")
    assert not list((tmp_path / "good").glob("*.pkl"))
    damages = {"config.json": b"{not json", "obs_rms.json": b'{"mean": [1, 2], "var": [-1, 0], "count": 3}',
               "actions.json": b'{"mode": "energy", "bogus": 1}', "td3.zip": b"PK\x03\x04 garbage"}
    for i, (name, content) in enumerate(damages.items()):
        bad = tmp_path / f"bad{i}"
        shutil.copytree(tmp_path / "good", bad)
        (bad / name).write_bytes(content)
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            TD3Agent.load(bad)
    gone = tmp_path / "gone"
    shutil.copytree(tmp_path / "good", gone)
    (gone / "obs_rms.json").unlink()
    with pytest.raises(ValueError, match="obs_rms.json"):
        TD3Agent.load(gone)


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


@pytest.mark.slow
def test_the_score_tuned_yardsticks_pick_by_the_leaderboards_score():
    """fixed_gain_score and constant maximize the score (from the episode metrics) on the training
    split; on the weak user the score prefers a smaller gain than the reward does."""
    from baselines.constant import ConstantAgent
    from baselines.fixed_gain import ScoreTunedFixedGainAgent
    from exo_hri_bench.icpg.metrics import score_of

    gains = (1.0, 17.8, 35.5)
    by_score = ScoreTunedFixedGainAgent().train(lambda: PaperEnv("weak"), episodes=1, gains=gains)
    by_return = FixedGainAgent().train(lambda: PaperEnv("weak"), episodes=1, gains=gains)
    assert by_score.gain == max(by_score.tuning, key=by_score.tuning.get)
    assert all(0.0 <= v <= 100.0 for v in by_score.tuning.values())  # scores, not returns
    assert by_score.tuning != by_return.tuning and by_score.gain != by_return.gain

    const = ConstantAgent().train(lambda: PaperEnv("weak"), budget_steps=900, seed=0)
    values = {float(k): v for k, v in const.state["tuning"].items()}
    best = max(values, key=lambda k: (values[k], k))  # the larger candidate on ties (grid_search)
    assert len(values) == 3 and const.e_eff_j == pytest.approx(best, rel=1e-5)
    env = PaperEnv("weak", "train")
    obs, _ = env.reset(seed=5)
    actions, done, info = set(), False, {}
    while not done:  # one constant action whatever the user does, and its episode scores as tuned
        a = const.act(obs, info)
        actions.add(float(a[0]))
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc
    assert actions == {float(np.float32(const.e_eff_j / env.e_eff_max_j))}
    assert 0.0 <= score_of(info["episode_metrics"]) <= 100.0
    with pytest.raises(ValueError, match="energy"):
        ConstantAgent().train(lambda: PaperEnv("weak", action_mode="gain"), budget_steps=900)
    with pytest.raises(ValueError, match="objective"):
        ConstantAgent(objective="vibes")


def test_training_leaves_no_log_folders_behind(tmp_path, monkeypatch):
    """SB3's default logger makes an empty tempdir/SB3-<time> folder per learn(), even at verbose=0;
    every learner trains through one path, which gives SB3 a logger that writes nothing."""
    import tempfile

    from baselines.sb3_agents import PPOAgent

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    TD3Agent(TD3Config(seed=1, learning_starts=10, batch_size=8)).train(lambda: PaperEnv("strong"), 20)
    PPOAgent(n_steps=16, n_epochs=1, batch_size=16).train(lambda: PaperEnv("strong"), 16)
    assert tempfile.gettempdir() == str(tmp_path)  # the check would see a folder made there
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_the_open_loop_probe_reads_the_clock_only():
    """best_schedule picks, per time bin, the frequency in band for most of the draws' scored time;
    the agent's action depends on info['time_s'] alone; the constant on a physics task is the same
    tuning with one bin."""
    from baselines.constant import ConstantAgent
    from baselines.open_loop import OpenLoopAgent, best_schedule
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.specs.taskspec import EpisodeDraw

    draws = [EpisodeDraw((1.8, 2.2), 10.0, 0.05)] * 3 + [EpisodeDraw((1.3, 2.2), 10.0, 0.05)]
    omega = best_schedule(draws, 20.0, 10.0)
    assert omega[1] == pytest.approx(2.2, abs=0.05) and abs(omega[0] - 1.8) <= 0.05
    agent = OpenLoopAgent(draws=50).train(lambda: IndegoEnv("population"), 0, 0)
    assert OpenLoopAgent.reads_observation is False and ConstantAgent.reads_observation is False
    a = agent.act(np.array([5.0, 1.0, 1.7, 1.6], np.float32), {"time_s": 12.3})
    b = agent.act(np.array([-80.0, 9.0, 2.4, 2.0], np.float32), {"time_s": 12.3})
    assert a == b and agent.act(a, {"time_s": 0.0}).shape == (1,)
    with pytest.raises(ValueError, match="time_s"):
        agent.act(a, {})
    const = ConstantAgent().train(lambda: IndegoEnv("population"), 0, 0)
    assert "omega_rad_s" in const.state["tuning"] and 1.0 <= const.state["tuning"]["omega_rad_s"] <= 2.5


@pytest.mark.slow
def test_the_affine_probe_tunes_gain_and_offset_together():
    from baselines.affine import GAINS, OFFSETS_J, AffineAgent

    agent = AffineAgent(episodes_per_pair=1).train(lambda: PaperEnv("weak"), 0, 0)
    assert len(agent.state["tuning"]) == len(GAINS) * len(OFFSETS_J)
    best = max(agent.state["tuning"].values())
    assert agent.state["tuning"][f"{agent.state['gain']:g}E{agent.state['offset_j']:+g}J"] == best
    obs = np.array([10.0, 0.0, 1.5, 1.5], np.float32)
    e = agent.state["gain"] * 10.0 + agent.state["offset_j"]
    assert float(agent.act(obs)[0]) == pytest.approx(e / 250.0, abs=1e-6)
    with pytest.raises(ValueError, match="gain"):
        AffineAgent(gain=0.0)
