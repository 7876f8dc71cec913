"""Domain ``indego``: a muscle-actuated user in an iCPG-driven Indego on a treadmill (dm_control).

Three pieces, as in dm_control's suite: :class:`Physics` (the scene's named accessors), :class:`IndegoTask`
(the simulated user, the device loop, observations and reward) and factories per task, built from the
data files in ``tasks/indego/``. An agent step is the paper's 10 Hz decision: the agent sets E_eff and
the device loop (:mod:`exo_hri_bench.control.loop`) runs 20 sensor periods of 5 ms with it.

dm_control's ``Environment.step`` would step the physics itself after ``before_step``; here the plant
must be stepped by the device loop (user and sensors between physics steps), so
:class:`IndegoEnvironment` asks the task to advance instead. Everything else — time limit,
observations, ``TimeStep`` — is dm_control's.
"""

from __future__ import annotations

import collections
import math
from typing import Any

import dm_env
import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from exo_hri_bench.control.loop import ClosedLoop, LoopConfig
from exo_hri_bench.icpg.agent import AGENT_DT_S, E_EFF_MAX_J, GAIN_MAX, ActionMap, ActionMapped, PaperState
from exo_hri_bench.icpg.rewards import TERM_NAMES, RewardConfig, reward_terms, total_reward
from exo_hri_bench.model.physics import ExoHRIPhysics, make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.specs import TASK_FILES
from exo_hri_bench.specs.taskspec import SPLITS, TaskSpec, load_task
from exo_hri_bench.user.profile import UserProfile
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
    """The human + Indego scene (named accessors of :class:`ExoHRIPhysics`)."""


class IndegoTask(ActionMapped, base.Task):
    """The iCPG personalization task of one :class:`~exo_hri_bench.specs.taskspec.TaskSpec`.

    ``split`` picks the training users and schedules or the evaluation ones (held-out users for
    cohorts; the paper's test schedules). ``user_index`` fixes a held-out user (evaluation only).
    ``random`` seeds the task's one generator (an int, or a ``numpy.random.Generator``).
    """

    def __init__(self, spec: TaskSpec, split: str = "train", action_mode: str = "energy",
                 observation_mode: str = "paper", loop: LoopConfig | None = None,
                 reward: RewardConfig | None = None, e_eff_max_j: float = E_EFF_MAX_J, gain_max: float = GAIN_MAX,
                 user_index: int | None = None, random=None) -> None:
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
        super().__init__(random=None)
        self.spec, self.split, self.observation_mode = spec, split, observation_mode
        self.loop_config = loop or LoopConfig()
        self.reward_config = reward or spec.reward_config()
        self.user_index = user_index
        self.seed(random)
        self._loops: dict[UserProfile, ClosedLoop] = {}
        self.loop: ClosedLoop | None = None
        self.action_map = action_map
        self._state = PaperState()
        self.e_eff = 0.0
        self.reward_terms: dict[str, float] = dict.fromkeys(TERM_NAMES, 0.0)

    def seed(self, random=None) -> None:
        """Re-seed the task's one generator (all episode randomness flows from it)."""
        self.rng = random if isinstance(random, np.random.Generator) else np.random.default_rng(random)

    # ------------------------------------------------------------------------------- episode
    def initialize_episode(self, physics: Physics) -> None:
        profile = self.spec.episode_user(self.split, self.rng, self.user_index)
        if physics.scene_config is None or physics.scene_config.user != profile.body:
            physics.rebuild(SceneConfig(user=profile.body))
            self._loops.clear()  # compiled for the old body
        if profile not in self._loops:
            if len(self._loops) > 8:
                self._loops.clear()
            self._loops[profile] = ClosedLoop(physics, profile, self.loop_config, self.reward_config)
        self.loop = self._loops[profile]
        self.profile = profile
        draw = self.spec.episode(self.split, self.rng, start=self.loop_config.icpg.omega_ss)
        self.loop.reset(draw.schedule, draw.segment_s, self.rng, band_rad_s=draw.band_rad_s)
        self.draw = draw
        self._state.reset(0.0, self.loop.cpg.state.omega)
        self._omega_before = self.loop.cpg.state.omega  # ω at the last agent step: R_F's Δω
        self.e_eff = 0.0
        self.reward_terms = dict.fromkeys(TERM_NAMES, 0.0)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        names = {"energy": "e_eff", "gain": "log_gain", "residual": "e_eff_residual"}
        return specs.BoundedArray((1,), np.float64, -1.0, 1.0, name=names[self.action_mode])

    def effective_energy(self, a: float) -> float:
        """E_eff (J) for a normalized action ``a`` ∈ [−1, 1] in the task's action mode."""
        return self.action_map.effective_energy(a, self.loop.energy_used)

    def action_for_energy(self, e_eff_j: float) -> np.ndarray:
        """The ``energy``-mode action for E_eff = ``e_eff_j`` (clipped to the box)."""
        return self.action_map.energy_action(e_eff_j, np.float64)

    def before_step(self, action, physics: Physics) -> None:
        a = float(checked_action(action, "indego task")[0])  # E_eff would be undefined otherwise
        self.e_eff = self.effective_energy(min(max(a, -1.0), 1.0))

    def advance(self, physics: Physics) -> None:
        """One agent period of the device loop with the E_eff of :meth:`before_step`."""
        self.loop.run_agent_period(self.e_eff)

    def after_step(self, physics: Physics) -> None:
        lp, rc = self.loop, self.reward_config
        s = lp.cpg.state
        e = lp.energy_used
        e_avg, w_avg = self._state.update(e, s.omega)
        # only the privileged tracking reward reads ω_d: the default one needs no lookup per step
        omega_d = lp.desired_frequency(max(lp.tick - 1, 0)) if rc.privileged else None
        self.reward_terms = reward_terms(e, e_avg, s.omega, w_avg, s.omega_ddot, s.rho, lp.jump, rc, omega_d,
                                         omega_step=s.omega - self._omega_before)
        self._omega_before = s.omega

    # -------------------------------------------------------------------------- observations
    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        lp = self.loop
        s = lp.cpg.state
        e, e_avg, omega, omega_avg = self.paper_observation()
        obs = collections.OrderedDict(energy=np.array([e]), energy_avg=np.array([e_avg]), omega=np.array([omega]),
                                      omega_avg=np.array([omega_avg]))
        if self.observation_mode == "extended":
            # what the device senses: the last encoder sample (the true angles before any sample)
            q = lp.device.read().q.copy() if lp.device.has_sample else physics.exo_joint_angles()
            phase = lp.cpg.gait_phase
            obs["exo_joint_angles"] = q
            obs["exo_joint_velocities"] = lp.estimator.joint_velocities
            obs["cpg_phase"] = np.array([math.sin(phase), math.cos(phase)])
            obs["rho"] = np.array([s.rho])
            obs["tau_hri"] = np.array(lp.tau_est, dtype=float)
        return obs

    def paper_observation(self) -> list[float]:
        """The ``paper`` observation's four entries (E, E_avg, ω, ω_avg) as floats, in
        :meth:`get_observation`'s order, without its arrays (the Gymnasium env's flat path)."""
        lp = self.loop
        return [lp.energy_used, self._state.energy_avg, lp.cpg.state.omega, self._state.omega_avg]

    def get_reward(self, physics: Physics) -> float:
        return total_reward(self.reward_terms)

    def get_termination(self, physics: Physics):
        # Never terminates: the harness means no fall. A diverged simulation truncates (discount 1).
        return 1.0 if self.loop.physics_error is not None else None

    # ------------------------------------------------------------------------------ metrics
    def episode_metrics(self) -> dict:
        return self.loop.episode_metrics()

    def info(self) -> dict:
        """Per-step diagnostics (hidden state included: for metrics and oracles, not for agents)."""
        lp = self.loop
        s = lp.cpg.state
        return {
            "time_s": lp.time_s, "omega": s.omega, "omega_desired": lp.desired_frequency(max(lp.tick - 1, 0)),
            "rho": s.rho, "energy": lp.energy_used, "energy_estimated": lp.energy, "energy_true": lp.energy_true,
            "e_eff": self.e_eff, "user_pushing": lp.user_pushing, "energy_jump": lp.jump,
            "physics_error": lp.physics_error,
            **{f"reward_{k}": v for k, v in self.reward_terms.items()},
        }


class IndegoEnvironment(control.Environment):
    """dm_control ``Environment`` whose plant is advanced by the task's device loop."""

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        reward, last = self.advance(action)
        observation = self._task.get_observation(self._physics)
        if self._flat_observation:
            observation = control.flatten_observation(observation)
        return dm_env.TimeStep(dm_env.StepType.LAST if last else dm_env.StepType.MID, reward, 1.0, observation)

    _started = False  # set by the first reset()

    def reset(self) -> dm_env.TimeStep:
        self._started = True
        return super().reset()

    @property
    def needs_reset(self) -> bool:
        """True before the first reset and after an episode's last step."""
        return self._reset_next_step

    def advance(self, action) -> tuple[float, bool]:
        """:meth:`step` but the observation (which the Gymnasium env builds flat): the task's hooks in
        dm_control's order; returns the reward and whether the episode ended. Not after a last step."""
        if self._reset_next_step:
            raise RuntimeError("a step after the episode ended (its last step was taken): call reset() first"
                               if self._started else "a step before the first reset(): call reset() first")
        self._task.before_step(action, self._physics)
        self._task.advance(self._physics)
        self._task.after_step(self._physics)
        reward = self._task.get_reward(self._physics)
        self._step_count += 1
        discount = 1.0 if self._step_count >= self._step_limit else self._task.get_termination(self._physics)
        self._reset_next_step = discount is not None or self._task.loop.done
        return reward, self._reset_next_step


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
         ) -> IndegoEnvironment:
    """The environment of task ``task_name`` (a file in ``tasks/indego/``)."""
    return make_from_spec(load_task(task_name), task_kwargs, environment_kwargs)


def make_from_spec(spec: TaskSpec, task_kwargs: dict | None = None, environment_kwargs: dict | None = None
                   ) -> IndegoEnvironment:
    """The environment of a task definition (e.g. one parsed with :func:`~exo_hri_bench.specs.taskspec.parse_task`)."""
    task = IndegoTask(spec, **(task_kwargs or {}))
    profile = spec.user if spec.user is not None else spec.heldout_users[0]
    physics = make_physics(SceneConfig(user=profile.body), physics_class=Physics)
    env_kwargs = dict(environment_kwargs or {})
    env_kwargs.setdefault("time_limit", spec.duration_s)
    return IndegoEnvironment(physics, task, control_timestep=AGENT_DT_S, **env_kwargs)


def _factory(name: str):
    def load(**kwargs) -> IndegoEnvironment:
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
