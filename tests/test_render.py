"""Gymnasium's render convention on every id: ``render_mode`` accepted by ``gym.make``, the metadata
set, ``None`` rendering nothing, and ``RecordVideo`` writing a file that plays (read back frame by
frame)."""

from __future__ import annotations

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo

import exo_hri_bench  # noqa: F401  (registers the ids)
from exo_hri_bench.envs.registration import ENV_IDS

SMALL = {"width": 96, "height": 64}


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_render_convention(env_id, tmp_path):
    env = gym.make(env_id, render_mode="rgb_array", **SMALL)
    meta = env.unwrapped.metadata
    assert "rgb_array" in meta["render_modes"] and meta["render_fps"] == 10
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: e == 0, disable_logger=True)
    env.reset(seed=0)
    for _ in range(6):
        env.step(env.action_space.sample())
    frame = env.unwrapped.render()
    assert frame.shape == (SMALL["height"], SMALL["width"], 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    frames = iio.imread(video, plugin="pyav") if _has_pyav() else np.stack(list(iio.imiter(video)))
    assert len(frames) >= 6 and frames[0].ndim == 3  # the reset frame and one per step

    quiet = gym.make(env_id, **SMALL)
    quiet.reset(seed=0)
    assert quiet.render() is None


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def test_the_reduced_env_draws_its_episode():
    """The paper env's frame shows the episode so far: more of it drawn after more steps."""
    env = gym.make("ExoHRI/PaperWeak-v1", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    early = env.render().astype(int)
    for _ in range(100):
        env.step(env.action_space.sample())
    late = env.render().astype(int)
    assert np.abs(late - early).sum() > np.abs(early - early).sum() + 1000


def test_a_render_mode_it_does_not_have_is_refused():
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.envs.paper import PaperEnv
    from exo_hri_bench.validation import ConfigError

    with pytest.raises(ConfigError, match="render_mode"):
        PaperEnv(render_mode="human")
    with pytest.raises(ValueError, match="render_mode"):
        IndegoEnv(render_mode="human")
