"""The Gymnasium env of the physics tasks: an adapter of :class:`~exo_hri_bench.control.episode.Episode`
(the dm_control task, :mod:`exo_hri_bench.suite.indego`, is the other)."""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from exo_hri_bench.control.episode import LoopConfig
from exo_hri_bench.icpg.agent import AGENT_DT_S, E_EFF_MAX_J, GAIN_MAX, ActionMapped
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.specs import TASK_FILES
from exo_hri_bench.specs.episodes import TaskEpisodes
from exo_hri_bench.specs.taskspec import load_task
from exo_hri_bench.suite.indego import OBSERVATION_KEYS, checked_task_args, checked_user_index
from exo_hri_bench.validation import ConfigError, checked_action, require_instance

#: Observation bounds per key (low, high); values are clipped into them (only a diverging simulation
#: could leave them, and it ends the episode).
_BOUNDS = {
    "energy": (-1e6, 1e6), "energy_avg": (-1e6, 1e6), "omega": (0.0, 3.0), "omega_avg": (0.0, 3.0),
    "exo_joint_angles": (-np.pi, np.pi), "exo_joint_velocities": (-100.0, 100.0), "cpg_phase": (-1.0, 1.0),
    "rho": (0.0, 100.0), "tau_hri": (-1e4, 1e4),
}


def _parameters(fn) -> tuple[str, ...]:
    return tuple(n for n in inspect.signature(fn).parameters if n != "self")


class IndegoEnv(ActionMapped, gym.Env):
    """iCPG personalization on physics: a muscle-driven user walks in an Indego on a treadmill.

    **Description.** The user (:class:`~exo_hri_bench.user.profile.UserProfile`) has a hidden desired gait
    frequency ω_d that changes every segment (the task's schedule). Every ``pulse_period_s`` they
    compare the cadence they perceive (delayed) with ω_d and, through their Hill-type muscles (a
    muscle-redundancy solve at 100 Hz, so strength limits what they deliver), push along the motion
    when the gait is too slow, resist when too fast, and relax inside their band. The exo follows the
    iCPG's Fourier references with torque-limited PD servos at 200 Hz; the HRI energy E comes from the
    Pinocchio inverse-dynamics estimator over noisy encoder and motor-current samples. The agent sets
    E_eff, the energy that drives the iCPG, at 10 Hz.

    **Tasks** (``task``): the ranking tasks ``population`` and ``cohort`` (a new wearer per episode,
    desired frequencies, change times and band drawn per episode; ``split="test"`` meets the frozen
    held-out wearers), the paper's scenarios ``weak_muscle`` and ``strong_muscle`` (fixed schedules),
    and the single-user studies ``changing_intent`` (random schedules) and ``fatigue`` (120 s, 3CC-r
    fatigue). Definitions: ``tasks/indego/*.json``.

    **Action** (``Box(-1, 1, (1,), float32)``), clipped to the box; NaN or ±inf raise ``ValueError``.

    | mode | meaning |
    |---|---|
    | ``energy`` (default) | E_eff = a · ``e_eff_max_j`` (J); default 250 J |
    | ``gain`` | E_eff = g · E with g = ``gain_max`` ** a (a = 0 is the ACPG, E_eff = E) |
    | ``residual`` | E_eff = E + a · ``e_eff_max_j`` (J; a = 0 is the ACPG: a correction around it) |

    **Observation** (``Box(float32)``; each value clipped to its bound):

    | index | name | unit | mode |
    |---|---|---|---|
    | 0 | E, HRI energy since the episode start (eq. 3) | J | paper |
    | 1 | E_avg, its 10 s moving average | J | paper |
    | 2 | ω, iCPG gait frequency | rad/s | paper |
    | 3 | ω_avg, its 10 s moving average | rad/s | paper |
    | 4–7 | exo joint angles (encoders; L hip, R hip, L knee, R knee) | rad | extended |
    | 8–11 | exo joint velocities (estimator's filter) | rad/s | extended |
    | 12–13 | sin, cos of the iCPG gait phase | – | extended |
    | 14 | ρ, iCPG amplitude | deg | extended |
    | 15–18 | estimated τ_HRI per joint | N·m | extended |

    **Reward.** Eq. (11)–(13) (:mod:`exo_hri_bench.icpg.rewards`) on the controller's E, at every agent step;
    every term is in ``info`` as ``reward_<term>`` and they sum to the reward (``RewardConfig(kind=
    "tracking")``: the privileged tracking reward, for research only). The physics tasks detect
    interaction over one gait cycle, τ_E = 2π/ω(t) (``RewardConfig.jump_delay_cycles = 1``): within a
    cycle a relaxed user's limbs trade several joules with the exo through the cuffs, which hides a
    push at the paper's 50 ms, and over a whole cycle that exchange cancels. ε_E per task (2.5–7.3 J,
    the task files) is the threshold that best separates interaction from relaxing on the training
    split (``exo-hri-bench bench intent``; docs/calibration.md).

    **Starting state.** After a 2 s warm-up walk with the relaxed user at Ω (ω = 1.5 rad/s, ρ = A_ρ),
    E = 0 and the averages at those values; sensor noise, pulse timing, random schedules and cohort
    users come from the env's seeded generator.

    **Episode end.** Never terminates (the harness keeps the user up); truncated after the task's
    duration (30 s = 300 steps; fatigue 120 s; changing_intent 40 s) or when the simulation diverges
    (``info["physics_error"]``). At the last step ``info["episode_metrics"]`` holds the metrics of
    :mod:`exo_hri_bench.icpg.metrics`: under ``"wearer"`` the score and its parts per segment (time in
    band, settled share, time to settle, error outside the band, effort; docs/scoring.md); the paper's
    time to band per segment, success and steady-state IAE; user effort (∫a², ∫|P|), interaction
    jumps, peak interaction torque, safety violations, smoothness, tracking error.

    **Arguments.** ``task``, ``split`` (``"train"``/``"test"``), ``action_mode``, ``observation_mode``
    (``"paper"``/``"extended"``), ``loop`` (:class:`~exo_hri_bench.control.episode.LoopConfig`: sensors,
    energy source ``"estimator"``/``"ground_truth"``), ``reward`` (:class:`RewardConfig`),
    ``e_eff_max_j``, ``gain_max``, ``user_index`` (a held-out cohort user), ``render_mode``
    (``"rgb_array"``), ``camera`` (``"side"``/``"front"``).

    **Pickling.** A pickled env carries its arguments and generator state, not the simulator state:
    the copy must be reset before stepping; a step before that raises, saying whether the original
    was mid-episode.

    **Cost.** One step is 100 ms of simulation: 20 physics steps of 5 ms with the user, the sensors and
    the estimator between them, in the compiled loop; ``exo-hri-bench bench env`` measures it against
    the ``mj_step`` time of its own model (docs/performance.md).

    **Versions.** The id's ``-vN`` is the task file's ``version``; the policy and what each version
    changed: docs/tasks.md and the CHANGELOG.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task: str = "weak_muscle", split: str = "train", action_mode: str = "energy",
                 observation_mode: str = "paper", loop: LoopConfig | None = None, reward: RewardConfig | None = None,
                 e_eff_max_j: float = E_EFF_MAX_J, gain_max: float = GAIN_MAX, user_index: int | None = None,
                 render_mode: str | None = None, camera: str = "side", width: int = 480, height: int = 360) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} (got {render_mode!r})")
        # every argument, for pickling
        self._args = {name: value for name, value in locals().items() if name in _ENV_ARGS}
        spec = load_task(task) if isinstance(task, str) and task in TASK_FILES else _unknown_task(task)
        self.action_map, self.user_index = checked_task_args(spec, split, action_mode, observation_mode, loop, reward,
                                                             e_eff_max_j, gain_max, user_index)
        self.task_spec, self.split, self.observation_mode = spec, split, observation_mode
        self.loop_config = loop or LoopConfig()
        self.reward_config = reward or spec.reward_config()
        self.episodes = TaskEpisodes(spec, split, self.loop_config, self.reward_config)
        self.rng = np.random.default_rng()
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, width, height
        self._keys = OBSERVATION_KEYS[observation_mode]
        low = np.concatenate([[_BOUNDS[k][0]] * w for k, w in self._keys]).astype(np.float32)
        high = np.concatenate([[_BOUNDS[k][1]] * w for k, w in self._keys]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.max_episode_steps = round(spec.duration_s / AGENT_DT_S)
        self._seeded = False
        self._needs_reset = True
        self._unpickled_mid_episode = False

    @property
    def physics(self):
        return self.episodes.physics

    @property
    def episode(self):
        """The episode in progress (:class:`~exo_hri_bench.control.episode.Episode`; None before the first reset)."""
        return self.episodes.episode

    @property
    def profile(self):
        """The user of the episode in progress (:class:`~exo_hri_bench.user.profile.UserProfile`)."""
        return self.episodes.profile

    @property
    def icpg_params(self):
        """The iCPG's :class:`~exo_hri_bench.icpg.cpg.ICPGParams` (as ``PaperEnv.icpg_params``)."""
        return self.loop_config.icpg

    def action_for_energy(self, e_eff_j: float) -> np.ndarray:
        """The ``energy``-mode action for E_eff = ``e_eff_j`` J (clipped to the box)."""
        return self.action_map.energy_action(e_eff_j, np.float64).astype(np.float32)

    def energy_for_frequency(self, omega: float) -> float:
        """The constant E_eff (J) whose iCPG steady state is ``omega`` (for oracles)."""
        return self.icpg_params.energy_for_frequency(omega)

    def with_reward(self, reward: RewardConfig) -> IndegoEnv:
        """A new env of this one's arguments whose reward is ``reward`` (e.g. the privileged tracking
        reward a diagnostic learner trains on); this env is left as it is."""
        require_instance(reward, RewardConfig, "IndegoEnv.with_reward's reward", optional=False)
        return IndegoEnv(**{**self._args, "reward": reward})

    def _observation(self, paper: list[float]) -> np.ndarray:
        if self.observation_mode == "paper":
            obs = np.array(paper, dtype=np.float32)
        else:
            extra = self.episode.extended_observation()
            obs = np.concatenate([np.array(paper), *(extra[k] for k, _ in self._keys[4:])], dtype=np.float32,
                                 casting="same_kind")
        # np.clip's value, NaN passed through, without its Python layers
        np.maximum(obs, self._obs_low, out=obs)
        return np.minimum(obs, self._obs_high, out=obs)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None or not self._seeded:
            self.rng = self.np_random  # one generator: the env's
            self._seeded = True
        if options and "user_index" in options:
            self.user_index = checked_user_index(self.task_spec, self.split, options["user_index"],
                                                 "options['user_index']")
        episode = self.episodes.reset(self.rng, self.user_index)
        self._needs_reset = False
        self._unpickled_mid_episode = False
        info = episode.info()
        info["user"] = {**self.profile.to_dict(), "band_rad_s": episode.band}
        info["schedule_rad_s"] = list(episode.schedule)
        info["segment_s"] = episode.segment_s
        return self._observation(episode.paper_observation()), info

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError(
                "IndegoEnv.step: this env was unpickled from one in mid-episode; a pickle carries the arguments "
                "and the generator, not the simulator state: call reset() first" if self._unpickled_mid_episode
                else "IndegoEnv.step: a step after the episode ended (its last step was taken): call reset() first"
                if self._seeded else "IndegoEnv.step: a step before the first reset(): call reset() first")
        a = float(checked_action(action, "IndegoEnv.step")[0])  # E_eff would be undefined otherwise
        episode = self.episode
        paper, _, info, done = episode.step(self.action_map.effective_energy(min(max(a, -1.0), 1.0),
                                                                             episode.energy_used))
        if done:
            self._needs_reset = True
            info["episode_metrics"] = episode.episode_metrics()
        return self._observation(paper), episode.reward, False, done, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.physics.render(height=self.height, width=self.width, camera_id=self.camera)

    def close(self) -> None:
        self.physics.free()
        super().close()

    def __getstate__(self) -> dict:
        return {"args": self._args, "rng": self.rng.bit_generator.state if self._seeded else None,
                "mid_episode": not self._needs_reset}

    def __setstate__(self, state: dict) -> None:
        self.__init__(**state["args"])
        self._unpickled_mid_episode = bool(state.get("mid_episode"))
        if state["rng"] is not None:
            self.rng.bit_generator.state = state["rng"]
            self._np_random = self.rng
            self._seeded = True


def _unknown_task(task):
    raise ConfigError(f"task must be one of {sorted(TASK_FILES)} (got {task!r})")


#: The env's arguments (what a pickle carries).
_ENV_ARGS = _parameters(IndegoEnv.__init__)
