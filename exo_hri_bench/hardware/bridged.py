"""The bridge as the emulator's device: every period the endpoint's supervisor makes reaches the plant
through the bridge (:class:`~exo_hri_bench.hardware.osl_exo.OslExo`: four opensourceleg actuator
objects in position mode, the bridge file's mounting and unit conversions) and simulated actuators
(:class:`~exo_hri_bench.hardware.sim_actuator.SimulatedActuator`, carrying the motor constants of the
SDK classes the file names) — what ``validate --bridge FILE`` runs its sessions through.

The hip module's IMU channel (the treadmill scene's four extra readings) is not an actuator: it
passes from the simulator's sensor model to the host unchanged.
"""

from __future__ import annotations

import numpy as np

from exo_hri_bench.hardware.bridge_file import BridgeSpec, load_bridge
from exo_hri_bench.hardware.osl_exo import OslExo
from exo_hri_bench.hardware.sim_actuator import SimulatedRig, sdk_constants


class BridgedDevice:
    """A :class:`~exo_hri_bench.simulator.device.SimulatedDevice` (``sim``) reached through the bridge:
    each period's target and sample (:meth:`step_sample`, what a position-mode endpoint and split
    mode's supervised device run) through the SDK objects; everything else — the clock, the physics,
    a new episode, the simulated world, ground truth — is the simulator's. Every period writes its
    target before the actuators read, so a new episode needs nothing of the bridge."""

    def __init__(self, sim, spec: BridgeSpec, constants: dict | None = None) -> None:
        self.sim = sim
        self.rig = SimulatedRig(sim, spec, constants=constants)
        self.exo = OslExo(self.rig.actuators, spec, clock=self.rig.sample_time)
        self.exo.start()  # reads the present posture; runs no period

    def __getattr__(self, name):  # the rest (clock, physics, plant, world, truth) is the simulator's
        if name == "sim":  # not set yet: no recursion
            raise AttributeError(name)
        return getattr(self.sim, name)

    def step_sample(self, joint_target: np.ndarray) -> tuple[float, np.ndarray]:
        """One period through the bridge: the target to the four actuators, their ``update()`` (the
        first runs the plant), the sample from their readings."""
        self.exo.write(joint_target)
        self.exo.update()
        sample = self.exo.read()
        imu = self.rig.sample[1][8:]  # the treadmill scene's IMU channel, as the simulator measured it
        return sample.t, (np.concatenate([sample.values, imu]) if len(imu) else sample.values)


class SimulatedBridge:
    """A bridge file with its actuators simulated: the motor constants are read once (each SDK class
    in its offline mode); :meth:`around` puts the bridge in front of a simulated device."""

    def __init__(self, spec: BridgeSpec | str) -> None:
        self.spec = load_bridge(spec) if isinstance(spec, str) else spec
        self.constants = {j.joint: sdk_constants(j) for j in self.spec.joints}

    def around(self, sim) -> BridgedDevice:
        return BridgedDevice(sim, self.spec, self.constants)

    def describe(self) -> str:
        """One line per joint: class, gear ratio, direction, zero, current unit, torque constant."""
        return "; ".join(f"{j.joint}: {j.cls.split(':')[1]} (gear {j.gear_ratio:g}, direction {j.direction:+d}, "
                         f"zero {j.zero_rad:g} rad, current in {j.current_unit}, "
                         f"{self.constants[j.joint].NM_PER_AMP:g} N·m/A)" for j in self.spec.joints)
