"""The episodes of one task definition: who wears the exo and what they want, drawn per episode, on
one compiled physics — what the Gymnasium env and the dm_control task both reset through."""

from __future__ import annotations

import numpy as np

from exo_hri_bench.control.episode import Episode, LoopConfig
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.specs.taskspec import SPLITS, TaskSpec
from exo_hri_bench.user.profile import UserProfile
from exo_hri_bench.validation import ConfigError

#: Users whose compiled episodes are kept before the cache starts over (a cohort draws many).
_KEPT_USERS = 8


class TaskEpisodes:
    """Episodes of ``spec``'s ``split``: each :meth:`reset` draws the user from the generator (held-out
    user ``user_index`` when set), recompiles the physics for a new body, keeps one :class:`Episode`
    per user, draws the schedule, its segments and the band, and starts the episode."""

    def __init__(self, spec: TaskSpec, split: str, loop: LoopConfig, reward: RewardConfig, physics=None,
                 physics_class=None) -> None:
        if split not in SPLITS:
            raise ConfigError(f"split must be one of {SPLITS} (got {split!r})")
        self.spec, self.split, self.loop_config, self.reward_config = spec, split, loop, reward
        first = spec.first_user
        kwargs = {} if physics_class is None else {"physics_class": physics_class}
        self.physics = physics if physics is not None else make_physics(SceneConfig(user=first.body), **kwargs)
        self._episodes: dict[UserProfile, Episode] = {}
        self._through = None
        self.episode: Episode | None = None
        self.profile: UserProfile | None = None
        self.draw = None

    def connect(self, through) -> None:
        """Reach each user's simulated device through ``through(episode)``, the device the episode's
        controller talks to from then on (:meth:`Episode.attach`): a network link to its emulator, a
        recorder around one; ``None``: the simulated device itself. Episodes built before are dropped."""
        self._through = through
        self._episodes.clear()

    def reset(self, rng: np.random.Generator, user_index: int | None = None) -> Episode:
        """The next episode, started (its first observation is ``episode.paper_observation()``)."""
        physics = self.physics
        physics.reset()  # as dm_control's reset context: MuJoCo's state cleared, then set up, then forward
        profile = self.spec.episode_user(self.split, rng, user_index)
        if physics.scene_config is None or physics.scene_config.user != profile.body:
            physics.rebuild(SceneConfig(user=profile.body))
            self._episodes.clear()  # compiled for the old body
        if profile not in self._episodes:
            if len(self._episodes) > _KEPT_USERS:
                self._episodes.clear()
            self._episodes[profile] = Episode(physics, profile, self.loop_config, self.reward_config)
            if self._through is not None:
                self._episodes[profile].attach(self._through(self._episodes[profile]))
        episode = self._episodes[profile]
        draw = self.spec.episode(self.split, rng, start=self.loop_config.icpg.omega_ss)
        episode.reset(draw.schedule, draw.segment_s, rng, band_rad_s=draw.band_rad_s)
        physics.after_reset()
        self.episode, self.profile, self.draw = episode, profile, draw
        return episode
