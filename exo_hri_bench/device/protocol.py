"""The boundary between the exo's controller and the plant: read sensors, write joint commands, a clock.

A controller (iCPG, estimator, agent) talks to an :class:`ExoDevice` only, so the same code can run
on the simulator (:class:`~exo_hri_bench.device.simulated.SimulatedExo`) and later on hardware
behind the same three calls. Names follow ros2_control's state/command interfaces: position and
effort are read, position is commanded.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from exo_hri_bench.estimation.sensors import SensorSample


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
        """Position commands for the four joints (rad, order joints.JOINTS, flexion positive)."""
