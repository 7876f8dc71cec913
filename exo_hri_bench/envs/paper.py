"""The reduced ("paper") environment: the iCPG paper's Simulink set-up as a Gymnasium env."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from exo_hri_bench.icpg import metrics
from exo_hri_bench.icpg.agent import AGENT_DT_S, E_EFF_MAX_J, GAIN_MAX, ActionMap, ActionMapped, PaperState
from exo_hri_bench.icpg.cpg import ICPG, ICPGParams
from exo_hri_bench.icpg.energy import DelayLine, StepDetector
from exo_hri_bench.icpg.rewards import TERM_NAMES, RewardConfig, reward_terms, total_reward
from exo_hri_bench.specs.scenarios import PaperScenario, load_paper_scenario
from exo_hri_bench.user.interacting import pulse_direction
from exo_hri_bench.validation import ConfigError, checked_action, require_instance


class PaperEnv(ActionMapped, gym.Env):
    """Reduced iCPG benchmark reproducing the paper's simplified simulation (Sec. IV-A).

    **Description.** An iCPG (eq. 2) sets the gait frequency ω of an exoskeleton. A simulated user with
    a hidden desired frequency ω_d applies rectangular interaction pulses: every ``pulse_period_s``
    they push (HRI energy E rises by one pulse) if the frequency they perceive is below ω_d − band,
    resist (E falls) if above ω_d + band, and relax inside the band. The agent sees the paper's state
    and sets the effective energy E_eff that drives the iCPG. ω_d follows a schedule that changes
    every 10 s and is hidden from the agent (it is in ``info`` for metrics and oracles only).

    **Action** (``Box(-1, 1, (1,), float32)``), clipped to the box; NaN or ±inf raise ``ValueError``.

    | mode | meaning |
    |---|---|
    | ``energy`` (default) | E_eff = a · ``e_eff_max_j`` (J); default 250 J, so a ∈ [−1, 1] ↔ E_eff ∈ [−250, 250] J |
    | ``gain`` | E_eff = g · E with g = ``gain_max`` ** a (log scale; a = 0 is the ACPG, g = 1) |
    | ``residual`` | E_eff = E + a · ``e_eff_max_j`` (J; a = 0 is the ACPG: a correction around it) |

    **Observation** (``Box((4,), float32)``, E within ±1e6 J, ω within [0, ω_max]), the paper's state (Sec. III-B):

    | index | name | unit |
    |---|---|---|
    | 0 | E, total HRI energy (eq. 3) | J |
    | 1 | E_avg, its 10 s moving average | J |
    | 2 | ω, iCPG gait frequency | rad/s |
    | 3 | ω_avg, its 10 s moving average | rad/s |

    **Reward.** Eq. (11)–(13) of :mod:`exo_hri_bench.icpg.rewards` with the scenario's constants
    (``tasks/paper/<name>.json``), evaluated at each agent step; the weak scenario adds the
    interaction-following credit R_F = K_F · s · Δω (K_F = 10: the gait moving the way the detected
    push or resistance points). Every term is in ``info`` as ``reward_<term>`` and they sum to the
    reward. ``reward=RewardConfig(kind="tracking")`` is the privileged tracking reward
    −K_track (ω − ω_d)² (it reads the hidden ω_d: for research, never the benchmark's reward).

    **Starting state.** ω = Ω, ρ = A_ρ, E = 0, averages at those values; the user's first pulse time
    is drawn uniformly within one period.

    **Episode end.** Never terminates; truncated after the schedule's duration (30 s = 300 steps).
    At the last step ``info["episode_metrics"]`` holds ``time_to_band_s`` (per segment), ``success``
    (every segment reached), ``steady_iae`` (∫|ω − ω_d| over 7–10, 18–20, 27–30 s), ``safety_violations``
    (agent steps with ω or ρ outside the reward's safe ranges), ``amplification`` (mean E_eff/E),
    ``interaction_jumps`` and ``smoothness_rms_omega_ddot``; definitions in :mod:`exo_hri_bench.icpg.metrics`.

    **Arguments.** ``scenario`` (``"weak"``, ``"strong"`` or a :class:`PaperScenario`),
    ``schedule`` (``"train"`` or ``"test"``), ``action_mode``, ``e_eff_max_j``, ``gain_max``,
    ``icpg`` (:class:`ICPGParams`), ``reward`` (:class:`RewardConfig`), ``render_mode`` (``None`` or
    ``"rgb_array"``), ``width``, ``height`` (pixels of a frame).

    **Rendering.** ``render_mode="rgb_array"``: :meth:`render` returns a frame of the episode so far —
    ω with the hidden ω_d (drawn for people; the agent never observes it), and the user's E with the
    agent's E_eff — at ``metadata["render_fps"]`` = 10 frames per simulated second, one per step, so
    ``gymnasium.wrappers.RecordVideo`` records in real time. ``None`` renders nothing.

    **Versions.** The id's ``-vN`` is the scenario file's ``version`` (docs/tasks.md).
    ``ExoHRI/PaperWeak-v1``'s reward adds interaction following, R_F, to eq. (11)–(13);
    ``ExoHRI/PaperWeak-v0`` is frozen with eq. (11)–(13) alone, its numbers written out in
    :data:`exo_hri_bench.envs.registration.PAPER_V0_REWARD`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / AGENT_DT_S)}

    def __init__(
        self,
        scenario: str | PaperScenario = "weak",
        schedule: str = "train",
        action_mode: str = "energy",
        e_eff_max_j: float = E_EFF_MAX_J,
        gain_max: float = GAIN_MAX,
        icpg: ICPGParams | None = None,
        reward: RewardConfig | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ) -> None:
        self._args = {name: value for name, value in locals().items() if name not in ("self", "__class__")}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"PaperEnv.render_mode must be None or one of {self.metadata['render_modes']} "
                              f"(got {render_mode!r})")
        if not all(isinstance(v, int) and not isinstance(v, bool) and 16 <= v <= 4096 for v in (width, height)):
            raise ConfigError(f"PaperEnv.width and height must be ints in [16, 4096] (got {width!r}, {height!r})")
        self.render_mode, self._frame_size, self._frames = render_mode, (width, height), None
        if not isinstance(scenario, str):
            require_instance(scenario, PaperScenario, "PaperEnv.scenario", optional=False)
        require_instance(icpg, ICPGParams, "PaperEnv.icpg")
        require_instance(reward, RewardConfig, "PaperEnv.reward")
        self.scenario = load_paper_scenario(scenario) if isinstance(scenario, str) else scenario
        self.schedule_name = schedule
        self.omega_schedule = self.scenario.schedule(schedule)
        self.action_map = ActionMap.checked("PaperEnv", action_mode, e_eff_max_j, gain_max)
        self.icpg_params = icpg or ICPGParams()
        self.reward_config = reward or self.scenario.reward_config()

        dt = self.icpg_params.dt
        self._substeps = round(AGENT_DT_S / dt)
        if abs(self._substeps * dt - AGENT_DT_S) > 1e-9:
            raise ConfigError(f"ICPGParams.dt ({dt}) must divide the agent period {AGENT_DT_S} s")
        user = self.scenario.user
        self._period_steps = max(1, round(user.pulse_period_s / dt))
        self._pulse_steps = max(1, round(user.pulse_duration_s / dt))
        self._segment_steps = round(self.scenario.segment_s / dt)
        self._episode_substeps = self._segment_steps * len(self.omega_schedule)
        self.max_episode_steps = self._episode_substeps // self._substeps

        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        # E is unbounded in principle; ±1 MJ is far beyond any human's interaction energy.
        w_max = self.icpg_params.omega_max
        self.observation_space = spaces.Box(
            np.array([-1e6, -1e6, 0.0, 0.0], np.float32), np.array([1e6, 1e6, w_max, w_max], np.float32)
        )

        self._cpg = ICPG(self.icpg_params)
        self._perceived = DelayLine(round(user.reaction_delay_s / dt))
        rc = self.reward_config
        self._jump = StepDetector(rc.jump_delay_s, rc.jump_threshold_j, dt, rc.jump_delay_cycles)
        self._state = PaperState()
        self._history: dict[str, list[float]] = {}

    # ----------------------------------------------------------------------------------- helpers
    def action_for_energy(self, e_eff_j: float) -> np.ndarray:
        """The action that yields E_eff = ``e_eff_j`` in ``energy`` mode (clipped to the box)."""
        return self.action_map.energy_action(e_eff_j)

    def energy_for_frequency(self, omega: float) -> float:
        """The constant E_eff (J) whose iCPG steady state is ``omega`` (for oracles)."""
        return self.icpg_params.energy_for_frequency(omega)

    def with_reward(self, reward: RewardConfig) -> PaperEnv:
        """A new env of this one's arguments whose reward is ``reward`` (e.g. the privileged tracking
        reward a diagnostic learner trains on); this env is left as it is."""
        require_instance(reward, RewardConfig, "PaperEnv.with_reward's reward", optional=False)
        return PaperEnv(**{**self._args, "reward": reward})

    def desired_frequency(self, substep: int | None = None) -> float:
        """ω_d at a substep (hidden from the agent; for metrics and the oracle)."""
        k = self._k if substep is None else substep
        return float(self.omega_schedule[min(k // self._segment_steps, len(self.omega_schedule) - 1)])

    @property
    def segment_starts_s(self) -> list[float]:
        return [i * self.scenario.segment_s for i in range(len(self.omega_schedule))]

    def _obs(self) -> np.ndarray:
        s = self._cpg.state
        return np.array([self._energy, self._state.energy_avg, s.omega, self._state.omega_avg], dtype=np.float32)

    # ------------------------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._cpg.reset()
        self._omega_before = self._cpg.state.omega  # ω at the last agent step: R_F's Δω
        self._k = 0
        self._energy = 0.0
        self._pulse_left = 0
        self._pulse_power = 0.0
        self._next_pulse = int(self.np_random.integers(0, self._period_steps))
        self._perceived.reset(self._cpg.state.omega)
        self._jump.reset(0.0)
        self._state.reset(0.0, self._cpg.state.omega)
        self._history = {k: [] for k in ("t", "omega", "omega_d", "energy", "e_eff", "rho", "pushing", "omega_ddot")}
        return self._obs(), {"time_s": 0.0, "omega": self._cpg.state.omega, "omega_desired": self.desired_frequency(0)}

    def _user_substep(self, dt: float) -> None:
        if self._k == self._next_pulse:
            self._next_pulse += self._period_steps
            omega_seen, omega_d, band = self._perceived.delayed, self.desired_frequency(), self.scenario.band_rad_s
            direction = pulse_direction(omega_seen, omega_d, band)
            if direction != 0.0:
                j = self.scenario.user.energy_jitter
                size = self.scenario.user.pulse_energy_j * self.np_random.uniform(1.0 - j, 1.0 + j)
                self._pulse_power = direction * size / (self._pulse_steps * dt)
                self._pulse_left = self._pulse_steps
        if self._pulse_left > 0:
            self._energy += self._pulse_power * dt
            self._pulse_left -= 1

    def step(self, action):
        a = checked_action(action, "PaperEnv.step")
        a_val = float(np.clip(a[0], -1.0, 1.0))
        dt = self.icpg_params.dt
        pushing = 0.0
        for _ in range(self._substeps):
            self._user_substep(dt)
            if self._pulse_left > 0:
                pushing = math.copysign(1.0, self._pulse_power)
            e_eff = self.action_map.effective_energy(a_val, self._energy)  # gain, residual: this substep's E
            self._cpg.step(e_eff)
            self._perceived.push(self._cpg.state.omega)
            self._jump.update(self._energy)
            self._k += 1

        s = self._cpg.state
        e_avg, w_avg = self._state.update(self._energy, s.omega)
        omega_d = self.desired_frequency(self._k - 1)
        jump = self._jump.jump_at(s.omega)
        terms = reward_terms(self._energy, e_avg, s.omega, w_avg, s.omega_ddot, s.rho, jump, self.reward_config,
                             omega_d, omega_step=s.omega - self._omega_before)
        self._omega_before = s.omega
        reward = total_reward(terms)
        t = self._k * dt
        h = self._history
        for key, val in (("t", t), ("omega", s.omega), ("omega_d", omega_d), ("energy", self._energy),
                         ("e_eff", e_eff), ("rho", s.rho), ("pushing", pushing), ("omega_ddot", s.omega_ddot)):
            h[key].append(val)
        truncated = self._k >= self._episode_substeps
        info: dict[str, Any] = {
            "time_s": t,
            "omega": s.omega,
            "omega_desired": omega_d,
            "rho": s.rho,
            "energy": self._energy,
            "e_eff": e_eff,
            "user_pushing": pushing,
            "energy_jump": jump,
            **{f"reward_{name}": terms[name] for name in TERM_NAMES},
        }
        if truncated:
            info["episode_metrics"] = self.episode_metrics()
        return self._obs(), reward, False, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._frames is None:
            from exo_hri_bench.envs.trace_frame import TraceFrames

            self._frames = TraceFrames(*self._frame_size, duration_s=self._episode_substeps * self.icpg_params.dt,
                                       omega_range=(0.0, self.icpg_params.omega_max))
        h = self._history
        return self._frames.draw(h["t"], h["omega"], h["omega_d"], h["energy"], h["e_eff"])

    # ------------------------------------------------------------------------------------ metrics
    def trajectory(self) -> dict[str, np.ndarray]:
        """The episode so far at the agent rate (t, omega, omega_d, energy, e_eff, rho, pushing, omega_ddot)."""
        return {k: np.asarray(v, dtype=float) for k, v in self._history.items()}

    def episode_metrics(self) -> dict[str, Any]:
        tr = self.trajectory()
        out = metrics.frequency_metrics(tr["t"], tr["omega"], self.omega_schedule, self.scenario.segment_s,
                                        self.scenario.band_rad_s, omega0=self.icpg_params.omega_ss)
        out["wearer"] = metrics.wearer_metrics(tr["t"], tr["omega"], self.omega_schedule, self.scenario.segment_s,
                                               self.scenario.band_rad_s)
        rc = self.reward_config
        return {
            **out,
            "safety_violations": metrics.safety_violations(tr["omega"], tr["rho"], (rc.omega_min, rc.omega_max),
                                                           (rc.rho_min, rc.rho_max)),
            "amplification": metrics.amplification(tr["energy"], tr["e_eff"]),
            "interaction_jumps": metrics.interaction_jumps(tr["pushing"] != 0),
            "smoothness_rms_omega_ddot": metrics.rms(tr["omega_ddot"]),
        }
