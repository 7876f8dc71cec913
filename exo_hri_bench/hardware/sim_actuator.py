"""Simulated actuators: opensourceleg's actuator interface (``ActuatorBase``) on this project's plant,
so a controller written for the SDK drives the simulated Indego and its wearer.

A :class:`SimulatedRig` holds the simulated device (plant, wearer, sensors) and one
:class:`SimulatedActuator` per joint, mounted as the bridge file says (gear ratio, direction, zero,
current unit) and carrying the motor constants of the SDK class the file names, read from that class
in the SDK's offline mode. One period of the plant runs when an actuator's ``update()`` finds it has
already read the latest sample — so each actuator is updated once per period, as in an SDK loop, and
the first ``update()`` of a period steps the plant with the targets the four actuators hold.

What is simulated: position mode (the Indego drive's own PD servo, the model's — gains set through
``set_position_gains`` are recorded, not applied), the encoders (the sensor model's joint angles; the
velocities noise-free), the current sensor (the sensor model's motor torque ÷ (NM_PER_AMP · gear)).
Not simulated: the current, voltage, torque, velocity and impedance modes (refused by name), voltage
(reads 0 V), temperatures (25 °C), homing (marks the actuator homed), and ``IDLE``, in which the
simulated drive keeps its last target (a real drive goes limp).
"""

from __future__ import annotations

import math

import numpy as np
from opensourceleg.actuators.base import (
    CONTROL_MODE_CONFIGS,
    CONTROL_MODES,
    MOTOR_CONSTANTS,
    ActuatorBase,
    ControlModeConfig,
)

from exo_hri_bench.device.protocol import DeviceError
from exo_hri_bench.hardware.bridge_file import BridgeSpec, JointSpec, actuator_class, actuator_kwargs, route_sdk_log
from exo_hri_bench.validation import ConfigError

#: The modes a simulated actuator runs.
SIMULATED_MODES = (CONTROL_MODES.IDLE, CONTROL_MODES.POSITION)
_ROOM_C = 25.0


def _nothing(actuator) -> None:
    return None


def sdk_constants(joint: JointSpec) -> MOTOR_CONSTANTS:
    """The motor constants of the SDK class ``joint`` names, read from an instance made in the SDK's
    offline mode with the bridge file's arguments (nothing is opened)."""
    cls = actuator_class(joint)
    if issubclass(cls, SimulatedActuator):
        raise ConfigError(f"joints.{joint.joint}: name the SDK class of the real actuator; the simulated "
                          "one takes its constants")
    try:
        return cls(**actuator_kwargs(joint, cls), offline=True).MOTOR_CONSTANTS
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"joints.{joint.joint}: {joint.cls} refused its arguments ({exc})") from None


class SimulatedActuator(ActuatorBase):
    """One joint of a :class:`SimulatedRig` behind opensourceleg's actuator interface (position mode)."""

    def __init__(self, rig: SimulatedRig, index: int, joint: JointSpec, motor_constants: MOTOR_CONSTANTS) -> None:
        self._rig, self._index, self._joint = rig, index, joint
        self._seen = -1  # the rig's cycle this actuator last read
        self._position = self._velocity = self._current = 0.0
        #: The (kp, ki, kd, ff) a controller set; the simulated drive keeps the model's servo law.
        self.position_gains: tuple[float, float, float, float] | None = None
        super().__init__(tag=joint.joint, gear_ratio=joint.gear_ratio, motor_constants=motor_constants,
                         frequency=round(rig.spec.rate_hz), offline=False)

    @property
    def _CONTROL_MODE_CONFIGS(self) -> CONTROL_MODE_CONFIGS:
        return CONTROL_MODE_CONFIGS(IDLE=ControlModeConfig(_nothing, _nothing),
                                    POSITION=ControlModeConfig(_nothing, _nothing, has_gains=True))

    def set_control_mode(self, mode: CONTROL_MODES) -> None:
        if mode not in SIMULATED_MODES:
            raise ValueError(f"{self.tag}: {getattr(mode, 'name', mode)} mode is not simulated (the simulated "
                             f"Indego drive runs {[m.name for m in SIMULATED_MODES]})")
        super().set_control_mode(mode)

    # ------------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self._is_open = self._is_streaming = True

    def stop(self) -> None:
        self._is_streaming = False

    def update(self) -> None:
        """Read this joint's sample; the first ``update()`` of a period runs the plant one period."""
        rig = self._rig
        if self._seen == rig.cycle:
            rig.step()
        self._seen = rig.cycle
        _, values, v = rig.sample
        i, j = self._index, self._joint
        self._position = j.gear_ratio * (j.zero_rad + j.direction * values[i])
        self._velocity = j.gear_ratio * j.direction * v[i]
        self._current = j.direction * values[4 + i] / (self.MOTOR_CONSTANTS.NM_PER_AMP * j.gear_ratio * j.amps_per_unit)

    def home(self, homing_voltage: int = 2000, homing_frequency=None, homing_direction: int = -1,
             output_position_offset: float = 0.0, current_threshold: int = 5000, velocity_threshold: float = 0.001,
             callback=None) -> None:
        """Marks the actuator homed (the simulated encoders are absolute)."""
        self._is_homed = True
        if callback is not None:
            callback()

    # ------------------------------------------------------------------------------ commands
    def set_motor_position(self, value: float) -> None:
        """The drive's target, motor side (rad): joint target = direction · (value / gear − zero)."""
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating) or not math.isfinite(value):
            raise ValueError(f"{self.tag}: a motor position must be a finite number of radians (got {value!r})")
        j = self._joint
        self._rig.targets[self._index] = j.direction * (value / j.gear_ratio - j.zero_rad)

    def set_position_gains(self, kp: float, ki: float, kd: float, ff: float) -> None:
        self.position_gains = (kp, ki, kd, ff)

    def _not_simulated(self, what: str):
        raise ValueError(f"{self.tag}: {what} is not simulated (position mode only)")

    def set_motor_voltage(self, value: float) -> None:
        self._not_simulated("voltage control")

    def set_motor_current(self, value: float) -> None:
        self._not_simulated("current control")

    def set_motor_torque(self, value: float) -> None:
        self._not_simulated("torque control")

    def set_output_torque(self, value: float) -> None:
        self._not_simulated("torque control")

    def set_current_gains(self, kp: float, ki: float, kd: float, ff: float) -> None:
        self._not_simulated("current control")

    def _set_impedance_gains(self, k: float, b: float) -> None:
        self._not_simulated("impedance control")

    # ------------------------------------------------------------------------------ readings
    @property
    def motor_position(self) -> float:
        return self._position

    @property
    def motor_velocity(self) -> float:
        return self._velocity

    @property
    def motor_current(self) -> float:
        return self._current

    @property
    def motor_torque(self) -> float:
        """Motor-side torque (N·m): current · NM_PER_AMP."""
        return self._current * self._joint.amps_per_unit * self.MOTOR_CONSTANTS.NM_PER_AMP

    @property
    def motor_voltage(self) -> float:
        return 0.0

    @property
    def case_temperature(self) -> float:
        return _ROOM_C

    @property
    def winding_temperature(self) -> float:
        return _ROOM_C


class SimulatedRig:
    """The simulated Indego and its wearer behind four :class:`SimulatedActuator` (``actuators``, by
    joint name). ``device``: a :class:`~exo_hri_bench.simulator.device.SimulatedDevice` at
    ``spec``'s rate; ``world(t)`` → (cadence the wearer feels, their desired frequency or ``None``,
    belt speed), asked whenever no one told the device its world (``None``: the device must be
    driven from outside, as an endpoint does). ``constants``: each joint's motor constants
    (:func:`sdk_constants` of the bridge file's classes by default)."""

    def __init__(self, device, spec: BridgeSpec, world=None, constants: dict | None = None) -> None:
        if abs(spec.dt - device.dt) > 1e-12:
            raise ConfigError(f"{spec.source}: rate_hz {spec.rate_hz:g} is not the simulated device's "
                              f"{1.0 / device.dt:g} Hz")
        route_sdk_log()
        self.device, self.spec, self.world = device, spec, world
        ph = device.physics
        self.targets = np.array(ph.data.ctrl[ph.indices.motors], float)
        self.cycle = 0
        self.sample = self._present()
        constants = constants or {j.joint: sdk_constants(j) for j in spec.joints}
        self.actuators = {j.joint: SimulatedActuator(self, i, j, constants[j.joint]) for i, j in enumerate(spec.joints)}

    def _present(self) -> tuple[float, np.ndarray, np.ndarray]:
        """A sample of the present instant, taken without running the plant (the posture at start)."""
        ph = self.device.physics
        values = np.zeros(12)
        values[:4] = ph.exo_joint_angles()
        return self.device.now(), values, np.array(ph.exo_joint_velocities(), float)

    def restart(self) -> None:
        """The device was reset (a new episode): the drives' targets and the posture now; the next
        ``update()`` runs a period."""
        ph = self.device.physics
        self.targets[:] = ph.data.ctrl[ph.indices.motors]
        self.cycle += 1
        self.sample = self._present()
        for a in self.actuators.values():
            a._seen = self.cycle

    def step(self) -> None:
        """One period of the plant with the actuators' targets."""
        dev = self.device
        if dev.periods_left == 0:
            if self.world is None:
                raise DeviceError("the simulated device has no world for this period (nothing drove it)")
            omega, desired, belt = self.world(dev.now())
            dev.drive(np.array([omega], float), desired, belt)
        t, values = dev.step_sample(self.targets)
        _, v = dev.ground_truth()
        self.sample = (t, values, np.array(v, float))
        self.cycle += 1

    def sample_time(self) -> float:
        """The time of the sample the actuators read last (s)."""
        return float(self.sample[0])

    @classmethod
    def for_task(cls, task: str, spec: BridgeSpec, seed: int = 0) -> SimulatedRig:
        """A rig on ``task``'s first test wearer, posed at the iCPG's start, the wearer relaxed at the
        gait's steady frequency on a belt at its walking speed (for a controller of the lab's own)."""
        device, omega, belt = posed_device(task, seed)
        rig = cls(device, spec, world=lambda t: (omega, None, belt))
        rig.restart()
        return rig


def posed_device(task: str, seed: int = 0):
    """``task``'s first test wearer in a simulated device, an episode begun from ``seed`` with the exo
    at the iCPG's start; the gait's steady frequency (rad/s) it starts at and its walking speed (m/s)."""
    from exo_hri_bench.control.controller import IcpgController
    from exo_hri_bench.control.episode import LoopConfig
    from exo_hri_bench.icpg.targets import walking_speed
    from exo_hri_bench.model.physics import make_physics
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.simulator.device import simulated_device
    from exo_hri_bench.specs.taskspec import load_task

    task_spec = load_task(task)
    profile = task_spec.first_user
    config = LoopConfig()
    device = simulated_device(make_physics(SceneConfig(user=profile.body)), profile, config.sensor_config())
    q, v = IcpgController(profile.body, config.sensor_config(), config.icpg, floating=False).reset()
    omega = config.icpg.omega_ss
    device.begin_episode(q, v, omega, np.random.default_rng(seed))
    return device, omega, walking_speed(profile.body.hip_height_m, omega)
