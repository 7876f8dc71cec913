"""Domain ``indego``: a muscle-actuated user in an iCPG-driven Indego on a treadmill (dm_control).

Three pieces, as in dm_control's suite: :class:`Physics` (the scene's named accessors), :class:`IndegoTask`
(the adapter of the episode: observations and reward as dm_control has them) and factories per task, built from the
data files in ``tasks/indego/``. An agent step is the paper's 10 Hz decision: the agent sets E_eff and
the device loop (:mod:`exo_hri_bench.control.episode`) runs 20 sensor periods of 5 ms with it.

The environment is dm_control's own ``Environment``: the task's ``before_step`` runs the agent step
(:meth:`Episode.step <exo_hri_bench.control.episode.Episode.step>`: the plant is stepped by the device
loop, the user and the sensors between physics steps), and :meth:`Physics.step` is then a no-op.
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from exo_hri_bench.control.episode import LoopConfig
from exo_hri_bench.icpg.agent import AGENT_DT_S, E_EFF_MAX_J, GAIN_MAX, ActionMap, ActionMapped
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.model.physics import ExoHRIPhysics, make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.specs import TASK_FILES
from exo_hri_bench.specs.episodes import TaskEpisodes
from exo_hri_bench.specs.taskspec import SPLITS, TaskSpec, load_task
from exo_hri_bench.validation import ConfigError, checked_action, require_instance

OBSERVATION_MODES = ("paper", "extended")

#: Observation keys and widths per mode (the Gymnasium env flattens them in this order).
OBSERVATION_KEYS: dict[str, tuple[tuple[str, int], ...]] = {
    "paper": (("energy", 1), ("energy_avg", 1), ("omega", 1), ("omega_avg", 1)),
}
OBSERVATION_KEYS["extended"] = OBSERVATION_KEYS["paper"] + (
    ("exo_joint_angles", 4), ("exo_joint_velocities", 4), ("cpg_phase", 2), ("rho", 1), ("tau_hri", 4),
)


class Physics(ExoHRIPhysics):
    """The human + Indego scene (named accessors of :class:`ExoHRIPhysics`). The episode's device loop
    steps it — the user and the sensors run between its steps — so dm_control's ``Environment.step``,
    which calls :meth:`step` after the task's ``before_step``, finds nothing left to do."""

    def step(self, nstep: int = 1) -> None:
        """Nothing: the task's ``before_step`` ran the agent step's physics (:class:`IndegoTask`)."""


class IndegoTask(ActionMapped, base.Task):
    """The iCPG personalization task of one :class:`~exo_hri_bench.specs.taskspec.TaskSpec`: the
    dm_control adapter of :class:`~exo_hri_bench.control.episode.Episode` (observations as dm_control's
    dict, the action as a normalized array).

    ``split`` picks the training users and schedules or the evaluation ones (held-out users for
    cohorts; the paper's test schedules). ``user_index`` fixes a held-out user (evaluation only).
    ``random`` seeds the task's one generator (an int, or a ``numpy.random.Generator``).
    """

    def __init__(self, spec: TaskSpec, split: str = "train", action_mode: str = "energy",
                 observation_mode: str = "paper", loop: LoopConfig | None = None,
                 reward: RewardConfig | None = None, e_eff_max_j: float = E_EFF_MAX_J, gain_max: float = GAIN_MAX,
                 user_index: int | None = None, random=None) -> None:
        checked = checked_task_args(spec, split, action_mode, observation_mode, loop, reward, e_eff_max_j, gain_max,
                                    user_index)
        super().__init__(random=None)
        self.spec, self.split, self.observation_mode, self.user_index = spec, split, observation_mode, checked[1]
        self.loop_config = loop or LoopConfig()
        self.reward_config = reward or spec.reward_config()
        self.action_map = checked[0]
        self.seed(random)
        self.episodes: TaskEpisodes | None = None

    def seed(self, random=None) -> None:
        """Re-seed the task's one generator (all episode randomness flows from it)."""
        self.rng = random if isinstance(random, np.random.Generator) else np.random.default_rng(random)

    @property
    def episode(self):
        """The episode in progress (:class:`~exo_hri_bench.control.episode.Episode`)."""
        return self.episodes.episode

    def initialize_episode(self, physics: Physics) -> None:
        if self.episodes is None or self.episodes.physics is not physics:
            self.episodes = TaskEpisodes(self.spec, self.split, self.loop_config, self.reward_config, physics)
        self.episodes.reset(self.rng, self.user_index)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        names = {"energy": "e_eff", "gain": "log_gain", "residual": "e_eff_residual"}
        return specs.BoundedArray((1,), np.float64, -1.0, 1.0, name=names[self.action_mode])

    def before_step(self, action, physics: Physics) -> None:
        a = float(checked_action(action, "indego task")[0])  # E_eff would be undefined otherwise
        ep = self.episode
        ep.step(self.action_map.effective_energy(min(max(a, -1.0), 1.0), ep.energy_used))

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        e, e_avg, omega, omega_avg = self.episode.paper_observation()
        obs = collections.OrderedDict(energy=np.array([e]), energy_avg=np.array([e_avg]), omega=np.array([omega]),
                                      omega_avg=np.array([omega_avg]))
        if self.observation_mode == "extended":
            obs.update(self.episode.extended_observation())
        return obs

    def get_reward(self, physics: Physics) -> float:
        return self.episode.reward

    def get_termination(self, physics: Physics):
        # Never terminates: the harness means no fall. The episode's end (its duration, a diverged
        # simulation, a device that stopped) truncates (discount 1).
        return 1.0 if self.episode.done else None


def checked_task_args(spec, split, action_mode, observation_mode, loop, reward, e_eff_max_j, gain_max, user_index):
    """The physics task's arguments checked, as both adapters take them: (the action map, the held-out
    user's index or None); a ConfigError naming the first bad one."""
    if split not in SPLITS:
        raise ConfigError(f"split must be one of {SPLITS} (got {split!r})")
    action_map = ActionMap.checked("IndegoTask", action_mode, e_eff_max_j, gain_max)
    if observation_mode not in OBSERVATION_MODES:
        raise ConfigError(f"observation_mode must be one of {OBSERVATION_MODES} (got {observation_mode!r})")
    require_instance(spec, TaskSpec, "IndegoTask.spec", optional=False)
    require_instance(loop, LoopConfig, "IndegoTask.loop")
    require_instance(reward, RewardConfig, "IndegoTask.reward")
    if user_index is not None:
        user_index = checked_user_index(spec, split, user_index, "user_index")
    return action_map, user_index


def checked_user_index(spec: TaskSpec, split: str, index: Any, what: str) -> int:
    """``index`` as the int of a held-out user of a cohort task's test split; a ConfigError naming
    ``what`` otherwise."""
    if split != "test" or spec.users is None:
        raise ConfigError(f"{what} selects a held-out user: only for split='test' of a cohort task")
    if not (isinstance(index, int | np.integer) and not isinstance(index, bool)
            and 0 <= index < len(spec.heldout_users)):
        raise ConfigError(f"{what} must be an int in [0, {len(spec.heldout_users)}) (got {index!r})")
    return int(index)


def make(task_name: str, task_kwargs: dict | None = None, environment_kwargs: dict | None = None
         ) -> control.Environment:
    """The environment of task ``task_name`` (a file in ``tasks/indego/``)."""
    return make_from_spec(load_task(task_name), task_kwargs, environment_kwargs)


def make_from_spec(spec: TaskSpec, task_kwargs: dict | None = None, environment_kwargs: dict | None = None
                   ) -> control.Environment:
    """The environment of a task definition (e.g. one parsed with :func:`~exo_hri_bench.specs.taskspec.parse_task`)."""
    task = IndegoTask(spec, **(task_kwargs or {}))
    profile = spec.first_user
    physics = make_physics(SceneConfig(user=profile.body), physics_class=Physics)
    env_kwargs = dict(environment_kwargs or {})
    env_kwargs.setdefault("time_limit", spec.duration_s)
    return control.Environment(physics, task, control_timestep=AGENT_DT_S, **env_kwargs)


def _factory(name: str):
    def load(**kwargs) -> control.Environment:
        return make(name, **kwargs)

    load.__name__ = load.__qualname__ = name
    load.__doc__ = f"The environment of task {name!r} (tasks/indego/{TASK_FILES[name]})."
    return load


#: Task name → factory, one per task file, as dm_control's suite lists its tasks.
TASKS = {name: _factory(name) for name in TASK_FILES}
#: The ranking tasks: users and what they want drawn per episode, held-out users frozen; the
#: leaderboard's default. The others are the paper's scenarios on physics (weak_muscle,
#: strong_muscle) and single-user studies (changing_intent, fatigue), for reproduction and analysis.
BENCHMARKING = ("population", "cohort")
