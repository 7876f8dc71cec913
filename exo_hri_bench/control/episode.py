"""One episode of a physics task, owned by one object (:class:`Episode`): the exo's controller, the device
it talks to, the simulated world and the scoring record, from the agent's E_eff to the next observation.

Per agent step (10 Hz; 20 sensor periods of 5 ms by default):

1. the controller (:class:`~exo_hri_bench.control.controller.IcpgController`) rolls the iCPG out over
   the period with the E_eff the agent set and makes the four motors' position commands;
2. the episode tells the simulated world what the user perceives (``drive``: the commanded cadence,
   the hidden desired frequency, the treadmill), and the controller hands the commands to the device
   in one block call, ``ExoDevice.exchange``, getting the period's sensor samples back;
3. the controller's Pinocchio estimator turns the samples into τ̂_HRI and the energy E(t) (eq. 3);
4. the episode scores the period from the simulator's ground truth (in C, :mod:`exo_hri_bench.simulator.score`),
   updates the paper's state (E, E_avg, ω, ω_avg) and the reward's terms (eq. 11–13).

The device is the simulated one (:class:`~exo_hri_bench.simulator.device.SimulatedDevice`), or a device
that reaches it — a network link, a recorder around one — given with :meth:`Episode.attach`. Observers
(:class:`~exo_hri_bench.control.runner.Observer`) see every period; :func:`~exo_hri_bench.control.
runner.run_episode`, the one episode loop, shows them the agent steps and the episode's end too.

A *warm-up* walk (the relaxed user at Ω, ``warmup_s``) precedes every episode, so t = 0 finds a
steady gait; E and the energy baseline restart at 0 there.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_hri_bench.control.controller import IcpgController, Period
from exo_hri_bench.device.protocol import DeviceError
from exo_hri_bench.estimation.inverse_dynamics import SensorFault
from exo_hri_bench.estimation.sensors import SensorConfig
from exo_hri_bench.icpg import metrics
from exo_hri_bench.icpg.agent import AGENT_DT_S, PaperState
from exo_hri_bench.icpg.cpg import ICPGParams
from exo_hri_bench.icpg.energy import StepDetector
from exo_hri_bench.icpg.rewards import TERM_NAMES, RewardConfig, reward_terms, total_reward
from exo_hri_bench.icpg.targets import walking_speed
from exo_hri_bench.simulator.device import PhysicsDiverged, simulated_device
from exo_hri_bench.simulator.score import CHANNELS, ENERGIES, CompiledScore
from exo_hri_bench.user.profile import UserProfile
from exo_hri_bench.validation import ConfigError, bounded, check_bounds, require_choice

ENERGY_SOURCES = ("estimator", "ground_truth")
SENSOR_MODELS = ("realistic", "noise_free")

#: Each record channel's width (1 unless named).
_WIDTHS = {"human_power": 6, "exo_q": 4, "exo_q_ref": 4, "tau_hri_true": 4, "tau_hri_est": 4}
#: Per-sample channels of the episode record (:meth:`Episode.record`) and their widths; arrays are
#: (n, width). ``t``, then the compiled scoring's channels in its order (csrc/score.c states it).
RECORD_CHANNELS: dict[str, int] = {"t": 1, **{name: _WIDTHS.get(name, 1) for name in CHANNELS}}


@dataclass(frozen=True)
class LoopConfig:
    """How the device loop runs. ``sensors`` picks the noise model of :class:`SensorConfig`."""

    sensors: str = "realistic"
    sensor_rate_hz: float = bounded(200.0, 10.0, 10_000.0, "Hz")
    energy_source: str = "estimator"
    #: Settling before an episode; the loop records it, so the bound caps its memory.
    warmup_s: float = bounded(2.0, 0.0, 60.0, "s")
    icpg: ICPGParams = field(default_factory=ICPGParams)
    #: Robustness checks (``exo-hri-bench validate``): every sensor noise σ times this factor, the
    #: motor-current torque reading's gain error, and the drives' PD gains (kp and kv) times a factor.
    sensor_noise_scale: float = bounded(1.0, 0.0, 100.0)
    torque_gain_error: float = bounded(0.0, -0.5, 0.5)
    servo_gain_scale: float = bounded(1.0, 0.1, 10.0)

    def __post_init__(self) -> None:
        require_choice(self, "sensors", SENSOR_MODELS)
        require_choice(self, "energy_source", ENERGY_SOURCES)
        check_bounds(self)
        if not isinstance(self.icpg, ICPGParams):
            raise ConfigError("LoopConfig.icpg must be an ICPGParams")

    def sensor_config(self) -> SensorConfig:
        make = SensorConfig.realistic if self.sensors == "realistic" else SensorConfig.noise_free
        base = make(rate_hz=self.sensor_rate_hz)
        k = self.sensor_noise_scale
        if k == 1.0 and self.torque_gain_error == 0.0:
            return base
        return dataclasses.replace(base, **{name: getattr(base, name) * k for name in NOISE_FIELDS},
                                   torque_gain_error=self.torque_gain_error)


#: SensorConfig's noise standard deviations (what ``sensor_noise_scale`` multiplies).
NOISE_FIELDS = ("encoder_noise_rad", "torque_noise_nm", "tilt_noise_rad", "gyro_noise_rad_s", "accel_noise_m_s2")


def scheduled_frequency(schedule, segment_s: float, t_s: float) -> float:
    """The desired frequency a schedule of ``segment_s``-long segments asks for at time ``t_s`` (the
    last segment's after the schedule ends)."""
    return float(schedule[min(int(t_s / segment_s + 1e-9), len(schedule) - 1)])


def scale_servo_gains(physics, factor: float) -> None:
    """Multiply the exo drives' position-servo gains (kp in gain and bias, kv in bias) by ``factor``."""
    m, motors = physics.model, physics.indices.motors
    m.actuator_gainprm[motors, 0] *= factor
    m.actuator_biasprm[motors, 1] *= factor
    m.actuator_biasprm[motors, 2] *= factor


class Episode:
    """Episodes of one user on one compiled physics: the controller, the device, the simulated world,
    the paper's state, the reward's terms and the scoring record.

    :meth:`reset` starts one from a draw (the schedule, its segments, the band) and a generator and
    returns the first observation; :meth:`step` holds E_eff for one agent step and returns the
    observation, the reward's terms, the step's info and whether the episode ended. The Gymnasium
    env and the dm_control task are adapters around it (the action ↔ E_eff map is theirs).
    """

    def __init__(self, physics, profile: UserProfile, config: LoopConfig, reward: RewardConfig) -> None:
        self.physics, self.profile, self.config = physics, profile, config
        if config.servo_gain_scale != 1.0:  # the drives' kp and kv, before the device reads its servo law
            scale_servo_gains(physics, config.servo_gain_scale)
        sens = config.sensor_config()
        floating = physics.scene_config.mode == "treadmill"
        #: The exo's controller (iCPG + estimator); it sees the device only through ExoDevice.
        self.controller = IcpgController(profile.body, sens, config.icpg, floating)
        self.dt, self.ticks_per_agent_step = self.controller.dt, self.controller.ticks_per_agent_step
        # the simulated device and its wearer, the plant loop in C (which holds the user's per-step
        # state — pulse clock, delay queues, active sets — and the user object only its configuration)
        self.device = simulated_device(physics, profile, sens)
        # and the period's end (energies, scoring record) from the plant's buffers, in C too
        self._score = CompiledScore(self.device.plant, self.dt, physics.indices.muscle_act, physics.indices.human_dof)
        self._via = None  # the attached device (attach); None: the simulated device itself
        self._period_hooks: tuple = ()
        self.controller_error: str | None = None
        self.reward_config = reward
        self._jump = StepDetector(reward.jump_delay_s, reward.jump_threshold_j, self.dt, reward.jump_delay_cycles)
        self._leg_length = profile.body.hip_height_m
        self._state = PaperState()
        self.e_eff = 0.0
        self.reward_terms: dict[str, float] = dict.fromkeys(TERM_NAMES, 0.0)
        self._q_seen: np.ndarray | None = None
        self._step_jump = (-1, 0.0)  # (tick, jump) of the last step

    # -------------------------------------------------------------------------- the device
    def attach(self, device) -> None:
        """The device the controller talks to from the next :meth:`reset` on: an
        :class:`~exo_hri_bench.device.protocol.ExoDevice` that reaches this episode's simulated device
        (a network link to its emulator, a recorder around one; :mod:`exo_hri_bench.simulator.link`),
        or ``None`` for the simulated device itself. Scoring always reads the simulator's truth."""
        self._via = device

    @property
    def link(self):
        """The attached device, or ``None`` (the controller talks to :attr:`device` directly)."""
        return self._via

    def observe(self, observers) -> None:
        """The observers whose ``on_period`` hook sees every period from now on (replacing the last ones)."""
        self._period_hooks = tuple(o.on_period for o in observers if hasattr(o, "on_period"))

    # ------------------------------------------------------------------------------- episode
    def reset(self, schedule: tuple[float, ...], segment_s, rng: np.random.Generator,
              band_rad_s: float | None = None) -> list[float]:
        """Start an episode: pose on the gait, seed sensor noise and user from ``rng``, warm up; the
        first observation (E, E_avg, ω, ω_avg). ``segment_s`` is one segment length or one per
        segment; ``band_rad_s`` the user's band this episode (their profile's when None)."""
        lengths = (float(segment_s),) * len(schedule) if np.ndim(segment_s) == 0 else tuple(map(float, segment_s))
        if len(lengths) != len(schedule):
            raise ConfigError(f"segment_s must be one length or {len(schedule)} of them (got {len(lengths)})")
        for length in lengths:
            periods = length / AGENT_DT_S
            if not (periods >= 1 and abs(periods - round(periods)) < 1e-9):  # so no period straddles a change
                raise ConfigError(f"segment_s ({length}) must be a whole number of agent periods ({AGENT_DT_S} s)")
        self.schedule = tuple(schedule)
        self.segment_s = lengths[0] if len(set(lengths)) == 1 and np.ndim(segment_s) == 0 else lengths
        self._starts = [float(x) for x in metrics.segment_bounds(len(self.schedule), lengths)[0]]
        self.band = self.profile.band_rad_s if band_rad_s is None else float(band_rad_s)
        self.device.set_band(self.band)
        self.n_ticks = round(sum(lengths) / self.dt)
        q, v = self.controller.reset()
        self.device.begin_episode(q, v, self.cpg.state.omega, rng)  # posed on the gait, the user on the exo
        arm = getattr(self._via, "arm", None)
        if arm is not None:  # a managed device (networked): to ACTIVE at the pose, last samples forgotten
            arm()
        self.controller_error = None
        self._q_seen = None
        self._last_estimate = (np.zeros(4), np.zeros(4))  # τ̂ and per-joint E before the first sample
        self.user_pushing = 0.0
        self.physics_error: str | None = None
        self.tick = 0
        self._rec = None
        self._score.reset()
        for _ in range(round(self.config.warmup_s / AGENT_DT_S)):
            self._period(0.0, None)  # relaxed: the user wants what they get
        self._score.set_baselines(self._e_est_raw, self._e_true_raw)
        self.energy, self.energy_true = 0.0, 0.0
        self._jump.reset(0.0)
        self.tau_est = np.zeros(4)
        self._omega0 = self.cpg.state.omega
        self._rec = {k: np.zeros((self.n_ticks, w)) for k, w in RECORD_CHANNELS.items()}
        self._rec["t"][:, 0] = (np.arange(self.n_ticks) + 1) * self.dt  # the time after each tick
        self._score.bind_record(self._rec)
        self._state.reset(0.0, self.cpg.state.omega)
        self._omega_before = self.cpg.state.omega  # ω at the last agent step: R_F's Δω
        self.e_eff = 0.0
        self.reward_terms = dict.fromkeys(TERM_NAMES, 0.0)
        self._step_jump = (-1, 0.0)  # (tick, jump) of the last step
        return self.paper_observation()

    def step(self, e_eff: float) -> tuple[list[float], dict[str, float], dict[str, Any], bool]:
        """Hold ``e_eff`` (J) for one agent step: the observation (E, E_avg, ω, ω_avg), the reward's
        terms (their sum is the reward), the step's :meth:`info`, and whether the episode ended (its
        duration, or the simulation diverged, or the device stopped answering)."""
        self.e_eff = e_eff
        self.run_agent_period(e_eff)
        rc, s = self.reward_config, self.cpg.state
        e = self.energy_used
        e_avg, w_avg = self._state.update(e, s.omega)
        # only the privileged tracking reward reads ω_d: the default one needs no lookup per step
        omega_d = self.desired_frequency(max(self.tick - 1, 0)) if rc.privileged else None
        self._step_jump = (self.tick, self._jump.jump_at(s.omega))  # read again by info()
        self.reward_terms = reward_terms(e, e_avg, s.omega, w_avg, s.omega_ddot, s.rho, self._step_jump[1], rc,
                                         omega_d, omega_step=s.omega - self._omega_before)
        self._omega_before = s.omega
        return [e, e_avg, s.omega, w_avg], self.reward_terms, self.info(), self.done

    @property
    def reward(self) -> float:
        """The last step's reward: the sum of :attr:`reward_terms`."""
        return total_reward(self.reward_terms)

    def paper_observation(self) -> list[float]:
        """The paper's observation now: E, E_avg, ω, ω_avg."""
        return [self.energy_used, self._state.energy_avg, self.cpg.state.omega, self._state.omega_avg]

    def extended_observation(self) -> dict[str, np.ndarray]:
        """What the device adds to the paper's observation: the last encoder sample the controller got
        (the true angles before any), the estimator's joint velocities, the gait phase, ρ, τ̂_HRI."""
        phase = self.cpg.gait_phase
        q = self._q_seen if self._q_seen is not None else self.physics.exo_joint_angles()
        return {"exo_joint_angles": np.array(q, dtype=float), "exo_joint_velocities": self.estimator.joint_velocities,
                "cpg_phase": np.array([math.sin(phase), math.cos(phase)]), "rho": np.array([self.cpg.state.rho]),
                "tau_hri": np.array(self.tau_est, dtype=float)}

    def info(self) -> dict[str, Any]:
        """Per-step diagnostics (hidden state included: for metrics and oracles, not for agents)."""
        s = self.cpg.state
        return {
            "time_s": self.time_s, "omega": s.omega, "omega_desired": self.desired_frequency(max(self.tick - 1, 0)),
            "rho": s.rho, "energy": self.energy_used, "energy_estimated": self.energy, "energy_true": self.energy_true,
            "e_eff": self.e_eff, "user_pushing": self.user_pushing,
            "energy_jump": self._step_jump[1] if self._step_jump[0] == self.tick else self.jump,
            "physics_error": self.physics_error,
            **{f"reward_{k}": v for k, v in self.reward_terms.items()},
        }

    def desired_frequency(self, tick: int | None = None) -> float:
        """ω_d (hidden from the agent) at a tick of the episode."""
        k = self.tick if tick is None else tick
        # metrics.segment_index's rule (a time at a change is the new segment's), in plain Python: once
        # per agent period and per info(), on the step's path
        i = bisect.bisect_right(self._starts, k * self.dt + 1e-9) - 1
        return float(self.schedule[min(max(i, 0), len(self.schedule) - 1)])

    @property
    def time_s(self) -> float:
        return self.tick * self.dt

    @property
    def done(self) -> bool:
        return self.tick >= self.n_ticks or self.physics_error is not None or self.controller_error is not None

    def run_agent_period(self, e_eff: float) -> None:
        """Hold ``e_eff`` (J) for one agent period; stops early if the physics diverges."""
        if not math.isfinite(e_eff):
            raise ValueError(f"E_eff must be finite (got {e_eff!r})")
        if self.done:
            return
        try:
            self._period(e_eff, self.desired_frequency())
        except PhysicsDiverged as exc:
            self.physics_error = str(exc)
        except (SensorFault, DeviceError) as exc:  # over a link: the samples stopped, or the device did
            if self.device.plant.diverged:
                self.physics_error = f"simulation diverged on the device near t = {self.time_s:.2f} s"
            else:
                self.controller_error = str(exc)

    # ----------------------------------------------------------------------------- one period
    def _period(self, e_eff: float, omega_d: float | None) -> None:
        """One agent period of the device loop (``omega_d=None``: the relaxed warm-up user)."""
        n = self.ticks_per_agent_step
        if self._rec is not None:
            n = min(n, self.n_ticks - self.tick)
        device = self.device if self._via is None else self._via
        s = self.cpg.state
        belt = walking_speed(self._leg_length, s.omega, s.rho)  # the treadmill matches the gait at its start
        start = device.now()
        try:
            t0 = time.perf_counter()
            plan = self.controller.plan(e_eff, n)
            plan_s = time.perf_counter() - t0
            # the simulated world: the user perceives the gait the controller commands (over a link:
            # the emulator's WORLD packet)
            device.drive(plan.omega, omega_d, belt)
            period = self.controller.execute(device, plan, plan_s)
        except PhysicsDiverged as exc:
            raise PhysicsDiverged(f"simulation diverged near t = {self.time_s:.2f} s ({exc})") from None
        if len(period.t) != n:
            period = self._hold_missing(period, n, start)
        if len(period.t):
            self._q_seen = period.values[-1, :4]
        self._last_estimate = (period.tau_est[-1], period.energy[-1])
        for hook in self._period_hooks:
            hook(self, period)
        self.user_pushing = float(self.device.truth.pushing[-1])
        self._score_period(n, e_eff, omega_d, period)

    def _hold_missing(self, period: Period, n: int, start: float) -> Period:
        """A period in which samples were lost on a link: the estimate at each of its ``n`` sensor
        periods is the newest one the controller had by then (its last sample's, held)."""
        tau, energy = np.empty((n, 4)), np.empty((n, 4))
        rows = np.rint((period.t - start) / self.dt).astype(int)
        last_tau, last_energy = self._last_estimate
        j = 0
        for i in range(n):
            while j < len(rows) and rows[j] <= i:  # (a late sample of the last period counts at once)
                last_tau, last_energy = period.tau_est[j], period.energy[j]
                j += 1
            tau[i], energy[i] = last_tau, last_energy
        return Period(period.plan, period.t, period.values, tau, energy, period.plan_s, period.exchange_s,
                      period.estimate_s)

    def _score_period(self, n: int, e_eff: float, omega_d: float | None, period) -> None:
        """The period's energies and scoring record from the device's ground truth (csrc/score.c)."""
        sc = self._score
        sc.run(self.tick, e_eff, omega_d, period.plan.roll, period.plan.q_ref, period.tau_est, period.energy)
        if self._rec is None:
            return
        k = slice(self.tick, self.tick + n)
        used = self._rec["energy" if self.config.energy_source == "estimator" else "energy_true"][k, 0]
        self._jump.update_block(used)
        self.energy, self.energy_true = self._carried("energy"), self._carried("energy_true")
        self.tau_est = period.tau_est[-1]
        self.tick += n

    def _carried(self, name: str) -> float:
        """One of the energies the scoring carries between periods (compiled_score.ENERGIES)."""
        return self._score.carried()[ENERGIES.index(name)]

    _e_est_raw = property(lambda self: self._carried("e_est_raw"))  # E and true E since the episode began
    _e_true_raw = property(lambda self: self._carried("e_true_raw"))
    _p_true_last = property(lambda self: self._carried("p_true_last"))
    _e_base = property(lambda self: self._carried("e_base"))  # their values at the end of the warm-up
    _e_true_base = property(lambda self: self._carried("e_true_base"))

    @property
    def cpg(self):
        """The controller's iCPG."""
        return self.controller.cpg

    @property
    def estimator(self):
        """The controller's estimator."""
        return self.controller.estimator

    def time_physics(self, on: bool) -> None:
        """Start (from 0) or stop accumulating the wall time spent inside ``mj_step`` (``bench env``)."""
        self.device.time_physics(on)

    @property
    def physics_wall_s(self) -> float:
        """Wall time inside ``mj_step`` since :meth:`time_physics` started it (s)."""
        return self.device.physics_wall_s

    @property
    def energy_used(self) -> float:
        """E as the controller sees it: the estimate, or the ground truth when configured."""
        return self.energy if self.config.energy_source == "estimator" else self.energy_true

    @property
    def jump(self) -> float:
        """E(t) − E(t − τ_E) (J) of the reward's detector, τ_E phase-locked to the gait when configured."""
        return self._jump.jump_at(self.cpg.state.omega)

    # --------------------------------------------------------------------------- the record
    def record(self) -> dict[str, np.ndarray]:
        """The episode so far at the sensor rate (channels :data:`RECORD_CHANNELS`; 1-wide flattened)."""
        return {k: (v[: self.tick, 0] if v.shape[1] == 1 else v[: self.tick]) for k, v in self._rec.items()}

    def episode_metrics(self) -> dict:
        """The benchmark's metrics (:mod:`exo_hri_bench.icpg.metrics`) over the episode so far."""
        r, rc = self.record(), self.reward_config
        out = metrics.frequency_metrics(r["t"], r["omega"], self.schedule, self.segment_s, self.band,
                                        omega0=self._omega0)
        out["wearer"] = metrics.wearer_metrics(r["t"], r["omega"], self.schedule, self.segment_s, self.band,
                                               r["activation_sq"], r["human_power"])
        out.update({
            "user_effort_activation": metrics.user_effort(r["t"], r["activation_sq"]) if len(r["t"]) > 1 else 0.0,
            "user_effort_work_j": metrics.absolute_work(r["t"], r["human_power"]) if len(r["t"]) > 1 else 0.0,
            "interaction_jumps": metrics.interaction_jumps(r["user_pushing"] != 0),
            "peak_interaction_torque_nm": metrics.peak_abs(r["tau_hri_true"]),
            "safety_violations": metrics.safety_violations(r["omega"], r["rho"], (rc.omega_min, rc.omega_max),
                                                           (rc.rho_min, rc.rho_max)),
            "smoothness_rms_omega_ddot": metrics.rms(r["omega_ddot"]),
            "tracking_error_deg": metrics.tracking_error_deg(r["exo_q_ref"], r["exo_q"]),
            "amplification": metrics.amplification(r["energy"], r["e_eff"]),
            "energy_estimation_error_j": float(abs(r["energy"][-1] - r["energy_true"][-1])) if len(r["t"]) else 0.0,
            "physics_error": self.physics_error,
        })
        return out
