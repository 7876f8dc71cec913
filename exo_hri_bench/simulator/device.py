"""The simulated device: :class:`~exo_hri_bench.device.protocol.ExoDevice` over the MuJoCo scene."""

from __future__ import annotations

import time
from collections.abc import Callable

import mujoco
import numpy as np

from exo_hri_bench.estimation.sensors import SensorConfig, SensorModel, SensorSample
from exo_hri_bench.model.physics import EXO_OF_SPANNED, HUMAN_SPANNED
from exo_hri_bench.simulator.plant import CompiledPlant


class SampledDevice:
    """What the simulated devices share: the exo's drives (their servo law, the hip module's joints),
    the device clock, and the samples of the last block, delivered as a device delivers them.

    A sample describes the instant a sensor period begins and is delivered when the period ends (one
    sample of bus latency, as on a fieldbus): encoders and IMU tilt and rate at that instant, the motor
    torque the drive produces there for the command in force — the PD servo's own law clipped at the
    motor limit, which is what a current sensor reports — and the hip module's linear acceleration at
    that instant, taken from the step the simulator computes from it. No simulator force enters.
    """

    def __init__(self, physics, sensors: SensorModel) -> None:
        self.physics = physics
        self.sensors = sensors
        m = physics.model.ptr
        self._steps = round(sensors.config.dt / m.opt.timestep)
        if self._steps < 1 or abs(self._steps * m.opt.timestep - sensors.config.dt) > 1e-9:
            raise ValueError(f"sensor period {sensors.config.dt} s must be a whole number of physics steps "
                             f"({m.opt.timestep} s)")
        idx = physics.indices
        self._motors = idx.motors
        self._gain = m.actuator_gainprm[self._motors, 0].copy()
        self._bias = m.actuator_biasprm[self._motors, :3].copy()
        self._limit = m.actuator_forcerange[self._motors].copy()
        self._ctrl_range = m.actuator_ctrlrange[self._motors].copy()
        self._root = None
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"indego/root_{a}/") for a in ("x", "z", "pitch")]
        if min(jids) >= 0:
            self._root = (np.array([m.jnt_qposadr[j] for j in jids]), np.array([m.jnt_dofadr[j] for j in jids]))
        self._offsets = np.empty(0)  # sample times within a block, dt · k
        self.restart_clock()

    def restart_clock(self) -> None:
        """Restart the device clock and forget the last samples (a new episode)."""
        self._t = 0.0
        self._block: dict | None = None
        self._measured: np.ndarray | None = None

    @property
    def rate_hz(self) -> float:
        return self.sensors.config.rate_hz

    @property
    def steps_per_sample(self) -> int:
        """Physics steps per sensor period."""
        return self._steps

    @property
    def has_sample(self) -> bool:
        """Whether a sample has been taken since the last reset (``read`` raises before)."""
        return self._block is not None

    def now(self) -> float:
        return self._t

    def read(self) -> SensorSample:
        """The sample taken at the start of the last period (raises before the first ``advance``)."""
        t, values = self.read_block()
        out = SensorSample.__new__(SensorSample)
        out.t, out.values = float(t[-1]), values[-1]
        return out

    def read_block(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (n,) and readings (n, 8 or 12; layout of :attr:`SensorSample.values`) of the samples
        the last :meth:`advance_block` took. Noise is drawn once per block and kept."""
        if self._block is None:
            raise RuntimeError("SimulatedExo.read before the first advance(): no sample has been taken yet")
        if self._measured is None:
            self._measured = self.sensors.measure(self._block["true"])
        return self._block["t"], self._measured

    def write(self, joint_targets: np.ndarray) -> None:
        self.physics.set_exo_targets(joint_targets)

    def take_samples(self, true: np.ndarray, truth: np.ndarray, v: np.ndarray, qvel: np.ndarray,
                     probes: dict[str, np.ndarray], origin: float | None = None, first: int = 0) -> None:
        """Deliver a block of samples: true sensor values (n, 8 or 12), the cuffs' torque on the exo
        joints (n, 4), exo joint velocities (n, 4), the whole ``qvel`` and the probed arrays. Their
        times are ``origin`` (the clock now, by default) + dt · (``first`` + k): a block delivered in
        pieces is stamped as the whole block would be."""
        n, dt = len(true), self.sensors.config.dt
        if len(self._offsets) < first + n:  # dt · k, kept
            self._offsets = dt * np.arange(first + n)
        t = (self._t if origin is None else origin) + self._offsets[first:first + n]
        self._t = float(t[-1]) + dt
        self._block = {"t": t, "true": true, "truth": truth, "v": v, "qvel": qvel, "probes": probes}
        self._measured = None

    @property
    def servo_law(self) -> dict[str, np.ndarray]:
        """The drives' position-servo law, per motor: ``gain``, ``bias`` (3), ``limit`` and
        ``ctrl_range`` (2 each) — what :meth:`motor_torque` evaluates."""
        return {"gain": self._gain, "bias": self._bias, "limit": self._limit, "ctrl_range": self._ctrl_range}

    @property
    def root_joints(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(qpos addresses, dof addresses) of the hip module's x, z, pitch joints; ``None`` if fixed."""
        return self._root

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """Simulation only, for scoring: the cuffs' torque on the exo joints and the joint velocities at
        the instant of the last sample (what a device can never read)."""
        tau, v = self.ground_truth_block()
        return tau[-1], v[-1]

    def probe_block(self, name: str) -> np.ndarray:
        """Simulation only: ``MjData.<name>`` at each sample of the last block (``qvel`` always)."""
        return self._block["qvel"] if name == "qvel" else self._block["probes"][name]

    def true_joint_angles_block(self) -> np.ndarray:
        """Simulation only: the exo joint angles (rad, before sensor noise) at the last block's samples."""
        return self._block["true"][:, :4]

    def ground_truth_block(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ground_truth` for every sample of the last block, (n, 4) each."""
        return self._block["truth"], self._block["v"]


class SimulatedExo(SampledDevice):
    """:class:`~exo_hri_bench.device.protocol.ExoDevice` over an :class:`~exo_hri_bench.model.physics.ExoHRIPhysics`,
    stepped from Python: ``advance`` steps the physics one sensor period and the caller does the rest
    of the plant (a user in Python) in between. For what the compiled plant does not hold — the
    estimation probes' gait-following user — and as the tests' oracle of the compiled loop."""

    def __init__(self, physics, sensors: SensorModel) -> None:
        super().__init__(physics, sensors)
        #: Benchmarks set this to accumulate the wall time spent inside ``mj_step`` (s).
        self.physics_wall_s: float | None = None

    def reset(self) -> None:
        """Restart the device clock and forget the last samples (a new episode)."""
        self.restart_clock()

    def motor_torque(self) -> np.ndarray:
        """τ = clip(kp·(q* − q) − kv·q̇): the position servo's output for the present command (itself held
        to the joint's command range, as the drive does) and state."""
        d = self.physics.data
        return self._servo(self.physics.exo_joint_angles(), self.physics.exo_joint_velocities(), d.ctrl[self._motors])

    def advance(self, each_physics_step: Callable[[int], None] | None = None) -> None:
        """Take a sample of the present instant and step the plant one sensor period, calling
        ``each_physics_step(0)`` (the rest of the plant, e.g. the user's muscles) before every physics step."""
        self.advance_block(1, each_physics_step)

    def advance_block(self, n: int, each_physics_step: Callable[[int], None] | None = None,
                      targets: np.ndarray | None = None, probes: tuple[str, ...] = ()) -> None:
        """``n`` sensor periods in a row: before period ``i`` write ``targets[i]`` (when given), call
        ``each_physics_step(i)`` before each physics step, and take sample ``i`` at the period's start.

        The hot loop only copies raw MuJoCo arrays; motor torques, readings and ground truth are
        computed for the whole block afterwards, with the same formulas as for one sample. ``probes``
        names further ``MjData`` arrays to copy at each sample (simulation only, for scoring), read
        back with :meth:`probe_block`."""
        self.take_samples(*self.block_samples(*self.step_block(n, each_physics_step, targets, probes)))

    def step_block(self, n: int, each_physics_step: Callable[[int], None] | None = None,
                   targets: np.ndarray | None = None, probes: tuple[str, ...] = ()) -> tuple[dict, np.ndarray | None]:
        """:meth:`advance_block`'s stepping: the raw MuJoCo copies of each sample (and, on a
        dense-Jacobian MuJoCo, the cuffs' torques), without delivering them."""
        m, d = self.physics.model.ptr, self.physics.data.ptr
        idx = self.physics.indices
        motors = self._motors
        # a contiguous slice writes faster than a fancy index, 200 times per simulated second
        write_at = slice(motors[0], motors[-1] + 1) if np.array_equal(motors, np.arange(motors[0], motors[-1] + 1)) \
            else motors
        sparse = idx.cuff_jac is not None
        raw = {"qpos": np.empty((n, m.nq)), "qvel": np.empty((n, m.nv)), "ctrl": np.empty((n, m.nu)),
               "qacc": np.empty((n, m.nv)), "ten_length": np.empty((n, m.ntendon)),
               "ten_velocity": np.empty((n, m.ntendon)), "ten_J": np.empty((n, d.ten_J.size)) if sparse else None,
               "probes": {name: np.empty((n, getattr(d, name).size)) for name in probes}}
        qpos, qvel, ctrl, qacc = raw["qpos"], raw["qvel"], raw["ctrl"], raw["qacc"]
        ten_l, ten_v, ten_j = raw["ten_length"], raw["ten_velocity"], raw["ten_J"]
        dense_truth = None if sparse else np.empty((n, 4))
        mj_step, extra = mujoco.mj_step, self._steps - 1
        if self.physics_wall_s is not None:  # timed stepping, for `bench env` only
            clock, raw_step = time.perf_counter, mujoco.mj_step

            def mj_step(m, d):
                t0 = clock()
                raw_step(m, d)
                self.physics_wall_s += clock() - t0
        # MjData's arrays are views of buffers that never move: look them up once, not 200 times a second
        d_qpos, d_qvel, d_ctrl, d_qacc = d.qpos, d.qvel, d.ctrl, d.qacc
        d_ten_l, d_ten_v, d_ten_j = d.ten_length, d.ten_velocity, d.ten_J
        probe_pairs = [(raw["probes"][name], getattr(d, name)) for name in probes]
        for i in range(n):
            if targets is not None:
                d_ctrl[write_at] = targets[i]
            if each_physics_step is not None:
                each_physics_step(i)
            qpos[i], qvel[i], ctrl[i] = d_qpos, d_qvel, d_ctrl
            for arr, view in probe_pairs:
                arr[i] = view
            mj_step(m, d)
            # qacc and tendon states now describe the instant sampled above
            qacc[i], ten_l[i], ten_v[i] = d_qacc, d_ten_l, d_ten_v
            if sparse:
                ten_j[i] = d_ten_j
            else:  # dense-Jacobian MuJoCo: through the named accessor, per sample
                dense_truth[i] = self.physics.interaction_torques()
            for _ in range(extra):
                if each_physics_step is not None:
                    each_physics_step(i)
                mj_step(m, d)
        return raw, dense_truth

    def block_samples(self, raw: dict, dense_truth: np.ndarray | None = None) -> tuple:
        """A block's raw MuJoCo copies (``qpos``, ``qvel``, ``ctrl``, ``qacc``, ``ten_length``,
        ``ten_velocity``, ``ten_J`` and ``probes``, one row per sample, as :meth:`step_block` takes
        them) as :meth:`take_samples`'s arguments: true readings, cuff torques, exo joint velocities,
        ``qvel``, probes."""
        idx, motors = self.physics.indices, self._motors
        qpos, qvel, qacc = raw["qpos"], raw["qvel"], raw["qacc"]
        q, v = qpos[:, idx.exo_qpos], qvel[:, idx.exo_dof]
        root = None
        if self._root is not None:
            qadr, vadr = self._root
            root = np.stack([qpos[:, qadr[2]], qvel[:, vadr[2]], qacc[:, vadr[0]], qacc[:, vadr[1]]], axis=1)
        tau = self._servo(q, v, raw["ctrl"][:, motors])
        true = np.hstack([q, tau] if root is None else [q, tau, root])
        if dense_truth is None:
            tension = (-idx.cuff_stiffness * raw["ten_length"][:, idx.cuffs]
                       - idx.cuff_damping * raw["ten_velocity"][:, idx.cuffs])
            jac = self.physics.cuff_jacobian(raw["ten_J"])
            truth = tension[:, 0, None] * jac[:, 0]
            for c in range(1, tension.shape[1]):  # cuff by cuff, the order the compiled loop sums in
                truth = truth + tension[:, c, None] * jac[:, c]
        else:
            truth = dense_truth
        return true, truth, v, qvel, raw["probes"]

    def _servo(self, q: np.ndarray, v: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        cmd = np.clip(ctrl, self._ctrl_range[:, 0], self._ctrl_range[:, 1])
        tau = self._gain * cmd + self._bias[:, 0] + self._bias[:, 1] * q + self._bias[:, 2] * v
        return np.clip(tau, self._limit[:, 0], self._limit[:, 1])



class PhysicsDiverged(RuntimeError):
    """The simulation produced a MuJoCo warning or a non-finite state."""


class SimulatedDevice(SampledDevice):
    """The simulated Indego with its wearer: an :class:`~exo_hri_bench.device.protocol.ExoDevice` whose
    :meth:`exchange` runs the whole plant — the user's muscles (configured by an
    :class:`~exo_hri_bench.user.interacting.InteractingUser`), MuJoCo's steps with the drives' PD
    servos, the sensors — in C (:class:`~exo_hri_bench.simulator.plant.CompiledPlant`, the one
    implementation; its Python statement is the tests' oracle, tests/oracle/plant.py).

    Two things only a simulation has are kept off the protocol and named so:

    * :meth:`drive` — the world around the device for the next exchange: the cadence the user
      perceives (the controller's gait frequency, what the user feels their legs do), the user's
      hidden desired frequency, and the treadmill's speed. The harness that runs a simulated episode
      calls it; a controller never does.
    * :attr:`truth` — ground truth for scoring (the cuffs' torques, probed ``MjData`` arrays, the
      noise-free joint angles, the user's action), which no device can read.
    """

    def __init__(self, physics, user, sensors: SensorModel, n_max: int, probes: tuple[str, ...] = ()) -> None:
        super().__init__(physics, sensors)  # checks the sensor period against the physics step
        self.user = user
        self.dt = sensors.config.dt
        self._probes = tuple(probes)
        self.plant = CompiledPlant(physics, self, user, n_max, self._probes)
        self.truth = SimulationTruth(self)
        d = physics.data.ptr
        idx = physics.indices
        self._belt_ctrl = (d.ctrl, idx.belt) if idx.belt >= 0 else None  # a live view, as set_belt_speed
        self._d = d
        self._drive: tuple[np.ndarray, float | None] | None = None
        self._row = 0  # the next period step_sample runs

    # ------------------------------------------------------------------------- ExoDevice
    def write(self, joint_targets: np.ndarray) -> None:
        self.exchange(np.asarray(joint_targets, float)[None])

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run the plant one sensor period per row of ``joint_targets`` with the world of the last
        :meth:`drive`; the samples taken. Raises :class:`PhysicsDiverged` if MuJoCo warned or the
        state became non-finite."""
        if self._drive is None:
            raise RuntimeError("SimulatedDevice.exchange before drive(): the simulated user has no cadence")
        omega, omega_d = self._drive
        self._drive = None
        out = self.plant.run(joint_targets, omega, omega_d)  # the gait's motion and the checks below included
        self.take_samples(out["true"], out["truth"], out["v"], out["qvel"], out["probes"])
        self.truth.pushing = out["pushing"]
        self._check_diverged()
        return self.read_block()

    def step_sample(self, joint_target: np.ndarray) -> tuple[float, np.ndarray]:
        """The next sensor period of the world the last :meth:`drive` described, for a device that
        takes one command per period (the networked emulator, :mod:`exo_hri_bench.simulator.endpoint`):
        the same plant, user and sensor noise as :meth:`exchange` of the whole period, one sample at a
        time, bit for bit — and the plant's buffers hold the period's samples so far, as after
        :meth:`exchange`, for scoring. Returns the sample's time and readings."""
        if self._drive is None:
            raise RuntimeError("SimulatedDevice.step_sample before drive(): the simulated user has no cadence")
        omega, omega_d = self._drive
        row = self._row
        if row >= len(omega):
            raise RuntimeError(f"step_sample beyond the {len(omega)} periods the last drive() described")
        if row == 0:
            self._origin = self.now()
        out = self.plant.run(np.asarray(joint_target, float)[None], omega[row:row + 1], omega_d, row=row)
        self._row = row + 1
        self.take_samples(out["true"], out["truth"], out["v"], out["qvel"], out["probes"], self._origin, row)
        self.truth.pushing = self.plant.out["pushing"][: row + 1]
        self._check_diverged()
        t, values = self.read_block()  # one (1, width) noise draw: the block's draws, in turn
        return float(t[0]), values[0]

    @property
    def periods_left(self) -> int:
        """Sensor periods of the last :meth:`drive` that :meth:`step_sample` has not run yet."""
        return 0 if self._drive is None else len(self._drive[0]) - self._row

    def _check_diverged(self) -> None:
        if self.plant.diverged:
            bad = [mujoco.mjtWarning(i).name for i, k in enumerate(self._d.warning.number) if k]
            raise PhysicsDiverged(f"MuJoCo warnings: {bad}")

    # ------------------------------------------------------------------ simulation only
    def drive(self, omega: np.ndarray, omega_desired: float | None, belt_speed_m_s: float) -> None:
        """The world for the next :meth:`exchange` (simulation only): the cadence the user perceives at
        each of its periods (rad/s), their desired frequency (``None``: the relaxed user, who wants
        what they get) and the treadmill's speed."""
        self._drive, self._row = (np.asarray(omega, float), omega_desired), 0
        if self._belt_ctrl is not None:  # physics.set_belt_speed, without the accessor's lookups
            ctrl, belt = self._belt_ctrl
            ctrl[belt] = -belt_speed_m_s

    def begin_episode(self, q: np.ndarray, v: np.ndarray, omega: float, rng: np.random.Generator) -> None:
        """A new episode from ``rng`` (simulation only): the sensor noise's generator seeded from it,
        then :meth:`reset` with it — the draws an episode's world makes, in their order."""
        self.sensors.rng = np.random.default_rng(rng.integers(2**63))
        self.reset(q, v, omega, rng)

    def reset(self, q: np.ndarray, v: np.ndarray, omega: float, rng: np.random.Generator) -> None:
        """A new episode (simulation only): MuJoCo's state reset, the exo posed at joint angles ``q``
        and velocities ``v`` with the user's hips and knees on it (cuffs at rest, ankles neutral), the
        drives commanding ``q``; the user restarted at cadence ``omega``."""
        ph = self.physics
        m, d = ph.model.ptr, self._d
        mujoco.mj_resetData(m, d)
        idx = ph.indices
        d.qpos[idx.exo_qpos], d.qvel[idx.exo_dof] = q, v
        d.qpos[idx.human_qpos[HUMAN_SPANNED]] = q[EXO_OF_SPANNED]
        d.qvel[idx.human_dof[HUMAN_SPANNED]] = v[EXO_OF_SPANNED]
        ph.set_exo_targets(q)
        mujoco.mj_forward(m, d)
        self.restart_clock()
        self.user.reset(omega, rng)
        self.plant.reset(q)
        self._drive = None
        self.truth.pushing = np.zeros(0)

    def set_band(self, band_rad_s: float) -> None:
        """The wearer's band for the episodes from now on (simulation only: a task may draw it per
        episode); refused outside the user's bounds."""
        from exo_hri_bench.user.interacting import BAND_RANGE_RAD_S

        lo, hi = BAND_RANGE_RAD_S
        if not (isinstance(band_rad_s, int | float) and lo <= band_rad_s <= hi):
            raise ValueError(f"band_rad_s must be in [{lo}, {hi}] rad/s (got {band_rad_s!r})")
        self.user.band = float(band_rad_s)
        self.plant.set_band(float(band_rad_s))

    def time_physics(self, on: bool) -> None:
        """Start (from 0) or stop accumulating the wall time spent inside ``mj_step`` (``bench env``)."""
        self.plant.time_physics(on)

    @property
    def physics_wall_s(self) -> float:
        return self.plant.physics_wall_s


class SimulationTruth:
    """Ground truth of the last exchange of a :class:`SimulatedDevice`, for scoring only."""

    def __init__(self, device: SimulatedDevice) -> None:
        self._exo = device
        self.device = device
        #: The user's action at each period of the last exchange: +1 push, −1 resist, 0 relaxed.
        self.pushing = np.zeros(0)

    def interaction_block(self) -> tuple[np.ndarray, np.ndarray]:
        """The cuffs' torque on the exo joints and the joint velocities at each sample, (n, 4) each."""
        return self._exo.ground_truth_block()

    def probe_block(self, name: str) -> np.ndarray:
        """``MjData.<name>`` at each sample (``qvel`` always; else a probe the device was made with)."""
        return self._exo.probe_block(name)

    def joint_angles_block(self) -> np.ndarray:
        """The exo joint angles before sensor noise at each sample (rad)."""
        return self._exo.true_joint_angles_block()


#: MjData arrays copied at every sample for scoring: muscle activations, actuator generalized forces.
SCORING_PROBES = ("act", "qfrc_actuator")


def simulated_device(physics, profile, sensors: SensorConfig) -> SimulatedDevice:
    """The simulated Indego worn by ``profile``'s user, sampled as ``sensors`` says, with the probes
    scoring reads; blocks of up to one agent period."""
    from exo_hri_bench.icpg.agent import AGENT_DT_S
    from exo_hri_bench.user.interacting import InteractingUser

    model = SensorModel(sensors, np.random.default_rng(0))  # reseeded by every begin_episode
    return SimulatedDevice(physics, InteractingUser(physics, profile), model, round(AGENT_DT_S / sensors.dt),
                           SCORING_PROBES)
