"""The boundary between the exo's controller and the plant: read sensors, write joint commands, a clock.

A controller (iCPG, estimator, agent) talks to an :class:`ExoDevice` only, so the same code can run
on the simulator (:class:`SimulatedExo`) and later on hardware behind the same three calls. Names follow
ros2_control's state/command interfaces (REFERENCE.md §8): position and effort are read, position is
commanded.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import mujoco
import numpy as np

from exo_hri_bench.sensors import SensorModel, SensorSample


class ExoDevice(Protocol):
    """What a controller may do with an exoskeleton."""

    @property
    def rate_hz(self) -> float:
        """The sensor/command rate (Hz)."""

    def now(self) -> float:
        """The device clock (s)."""

    def read(self) -> SensorSample:
        """The latest sensor sample: joint angles, motor torque (from current), IMU."""

    def write(self, joint_targets: np.ndarray) -> None:
        """Position commands for the four joints (rad, order cpg.JOINTS, flexion positive)."""


class SimulatedExo:
    """:class:`ExoDevice` over an :class:`~exo_hri_bench.model.physics.ExoHRIPhysics`.

    A sample describes the instant a sensor period begins and is delivered when the period ends (one
    sample of bus latency, as on a fieldbus): encoders and IMU tilt and rate at that instant, the motor
    torque the drive produces there for the command in force — the PD servo's own law clipped at the
    motor limit, which is what a current sensor reports — and the hip module's linear acceleration at
    that instant, taken from the step the simulator computes from it. No simulator force enters.
    ``advance`` steps the physics one sensor period; the caller does the rest of the plant (the user)
    in between.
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
        self._t = 0.0
        self._pending: tuple | None = None

    @property
    def rate_hz(self) -> float:
        return self.sensors.config.rate_hz

    def now(self) -> float:
        return self._t

    def motor_torque(self) -> np.ndarray:
        """τ = clip(kp·(q* − q) − kv·q̇): the position servo's output for the present command (itself held
        to the joint's command range, as the drive does) and state."""
        d = self.physics.data
        q, v = self.physics.exo_joint_angles(), self.physics.exo_joint_velocities()
        cmd = np.clip(d.ctrl[self._motors], self._ctrl_range[:, 0], self._ctrl_range[:, 1])
        tau = self._gain * cmd + self._bias[:, 0] + self._bias[:, 1] * q + self._bias[:, 2] * v
        return np.clip(tau, self._limit[:, 0], self._limit[:, 1])

    def read(self) -> SensorSample:
        """The sample taken at the start of the last period (raises before the first ``advance``)."""
        if self._pending is None:
            raise RuntimeError("SimulatedExo.read before the first advance(): no sample has been taken yet")
        t, q, tau, base = self._pending
        return self.sensors.sample(t, q, tau, base)

    def write(self, joint_targets: np.ndarray) -> None:
        self.physics.set_exo_targets(joint_targets)

    def advance(self, each_physics_step: Callable[[], None] | None = None) -> None:
        """Take a sample of the present instant and step the plant one sensor period, calling
        ``each_physics_step`` (the rest of the plant, e.g. the user's muscles) before every physics step."""
        m, d, ph = self.physics.model.ptr, self.physics.data.ptr, self.physics
        for k in range(self._steps):
            if each_physics_step is not None:
                each_physics_step()
            if k == 0:
                q, v, tau = ph.exo_joint_angles(), ph.exo_joint_velocities(), self.motor_torque()
                if self._root is not None:
                    qadr, vadr = self._root
                    tilt, rate = float(d.qpos[qadr[2]]), float(d.qvel[vadr[2]])
            mujoco.mj_step(m, d)
            if k == 0:  # qacc, tendon states and forces now describe the instant sampled above
                base = None if self._root is None else np.array([tilt, rate, d.qacc[vadr[0]], d.qacc[vadr[1]]])
                self._pending = (self._t, q, tau, base)
                self._truth = (ph.interaction_torques(), v)
        self._t += self.sensors.config.dt

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """Simulation only, for scoring: the cuffs' torque on the exo joints and the joint velocities at
        the instant of the last sample (what a device can never read)."""
        return self._truth
