"""The device loop of one episode: iCPG → joint references → PD servos, the user in the plant, and the
HRI energy from the estimator — everything between two agent decisions.

Per agent period (10 Hz; 20 sensor periods of 5 ms by default):

1. the iCPG rolls out the period with the E_eff the agent set, and its Fourier references become the
   four motors' position commands;
2. the controller hands them to the device in one block call, ``ExoDevice.exchange``, and gets the
   period's sensor samples back — on the simulated device (:class:`~exo_hri_bench.simulator.device.
   SimulatedDevice`) the user perceives the cadence (delayed), decides, solves for muscle
   excitations at 100 Hz, and MuJoCo steps with the drives' PD position servos (torque-limited);
3. the Pinocchio estimator turns the samples into τ̂_HRI and the energy E(t) (eq. 3) — or, as an
   option, the simulator's ground truth does.

Steps 1 and 3 are the controller (:class:`~exo_hri_bench.control.controller.IcpgController`), which
reaches the device only through :class:`~exo_hri_bench.device.protocol.ExoDevice`
(``tests/test_device_boundary.py`` checks it). This module is the simulation harness around it: it
owns the simulated device and runs the simulated world through the two handles the device names as
simulation-only — ``drive`` (the cadence the user perceives, their hidden desired frequency, the
treadmill), given to the controller as its ``world`` hook, and ``truth`` (ground truth, read only to
score). The plant's period and its scoring run in C (:mod:`exo_hri_bench.simulator.plant`,
:mod:`exo_hri_bench.simulator.score`); their Python statements are the tests' oracle.

A *warm-up* walk (the relaxed user at Ω, ``warmup_s``) precedes every episode, so t = 0 finds a
steady gait; E and the energy baseline restart at 0 there.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from exo_hri_bench.control.controller import IcpgController
from exo_hri_bench.device.protocol import DeviceError
from exo_hri_bench.estimation.inverse_dynamics import SensorFault
from exo_hri_bench.estimation.sensors import SensorConfig
from exo_hri_bench.icpg import metrics
from exo_hri_bench.icpg.agent import AGENT_DT_S
from exo_hri_bench.icpg.cpg import ICPGParams
from exo_hri_bench.icpg.energy import StepDetector
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.icpg.targets import walking_speed
from exo_hri_bench.simulator.device import PhysicsDiverged, simulated_device
from exo_hri_bench.simulator.score import ENERGIES, CompiledScore
from exo_hri_bench.user.profile import UserProfile
from exo_hri_bench.validation import ConfigError, bounded, check_bounds, require_choice

ENERGY_SOURCES = ("estimator", "ground_truth")
SENSOR_MODELS = ("realistic", "noise_free")
#: Where the plant's inner loop (the user's steps and MuJoCo's) runs: in C (csrc/plant.c), the one
#: implementation; ``auto`` and ``compiled`` both name it (``auto`` kept for configurations written
#: before the Python twin moved to the tests' oracle, tests/oracle/plant.py).
PLANTS = ("auto", "compiled")

#: Per-sample channels of the episode record (:meth:`ClosedLoop.record`); arrays are (n, width).
RECORD_CHANNELS: dict[str, int] = {
    "t": 1, "omega": 1, "omega_desired": 1, "rho": 1, "omega_ddot": 1, "energy": 1, "energy_true": 1,
    "e_eff": 1, "user_pushing": 1, "activation_sq": 1, "human_power": 6, "exo_q": 4, "exo_q_ref": 4,
    "tau_hri_true": 4, "tau_hri_est": 4,
}


@dataclass(frozen=True)
class LoopConfig:
    """How the device loop runs. ``sensors`` picks the noise model of :class:`SensorConfig`."""

    sensors: str = "realistic"
    sensor_rate_hz: float = bounded(200.0, 10.0, 10_000.0, "Hz")
    energy_source: str = "estimator"
    #: Settling before an episode; the loop records it, so the bound caps its memory.
    warmup_s: float = bounded(2.0, 0.0, 60.0, "s")
    icpg: ICPGParams = field(default_factory=ICPGParams)
    plant: str = "auto"
    #: Robustness checks (``exo-hri-bench validate``): every sensor noise σ times this factor, the
    #: motor-current torque reading's gain error, and the drives' PD gains (kp and kv) times a factor.
    sensor_noise_scale: float = bounded(1.0, 0.0, 100.0)
    torque_gain_error: float = bounded(0.0, -0.5, 0.5)
    servo_gain_scale: float = bounded(1.0, 0.1, 10.0)

    def __post_init__(self) -> None:
        require_choice(self, "sensors", SENSOR_MODELS)
        require_choice(self, "energy_source", ENERGY_SOURCES)
        check_bounds(self)
        require_choice(self, "plant", PLANTS)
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


class ClosedLoop:
    """The simulation harness: the controller, the simulated device and the scoring record, for
    episodes of one user on one compiled physics."""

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
        #: The device the controller talks to: the simulated device itself, or a link to it (a
        #: :class:`~exo_hri_bench.device.network.NetworkExo` whose endpoint wraps :attr:`device`).
        self.link = None
        self.controller_error: str | None = None
        self.reward_config = reward
        self._jump = StepDetector(reward.jump_delay_s, reward.jump_threshold_j, self.dt, reward.jump_delay_cycles)
        self._leg_length = profile.body.hip_height_m

    # ------------------------------------------------------------------------------- episode
    def reset(self, schedule: tuple[float, ...], segment_s, rng: np.random.Generator,
              band_rad_s: float | None = None) -> None:
        """Start an episode: pose on the gait, seed sensor noise and user from ``rng``, warm up.
        ``segment_s`` is one segment length or one per segment; ``band_rad_s`` the user's band this
        episode (their profile's when None)."""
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
        if self.link is not None:
            self.link.arm()  # the networked device: to ACTIVE at the pose, last episode's samples forgotten
        self.controller_error = None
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
        device = self.device if self.link is None else self.link
        s = self.cpg.state
        belt = walking_speed(self._leg_length, s.omega, s.rho)  # the treadmill matches the gait at its start

        def world(plan) -> None:  # the simulated world: the user perceives the gait the controller commands
            device.drive(plan.omega, omega_d, belt)  # (over a link: the emulator's WORLD packet)

        start = device.now()
        try:
            period = self.controller.step(device, e_eff, n, world)
        except PhysicsDiverged as exc:
            raise PhysicsDiverged(f"simulation diverged near t = {self.time_s:.2f} s ({exc})") from None
        if len(period.t) != n:
            period = self._hold_missing(period, n, start)
        self._last_estimate = (period.tau_est[-1], period.energy[-1])
        self.user_pushing = float(self.device.truth.pushing[-1])
        self._score_period(n, e_eff, omega_d, period)

    def _hold_missing(self, period, n: int, start: float):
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
        return type(period)(period.plan, period.t, period.values, tau, energy)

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
