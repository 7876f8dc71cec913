"""The boundary between the exo's controller and the plant: read sensors, write joint commands, a clock.

A controller (iCPG, estimator, agent) talks to an :class:`ExoDevice` only, so the same code can run
on the simulator (:class:`~exo_hri_bench.simulator.device.SimulatedDevice`) and later on hardware
behind the same three calls. Names follow ros2_control's state/command interfaces: position and
effort are read, position is commanded.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from exo_hri_bench.estimation.sensors import SensorSample


class DeviceError(RuntimeError):
    """The device refused an operation, or did not answer."""


@runtime_checkable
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

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The controller's block call: for each row of ``joint_targets`` (n, 4), command it for one
        sensor period; returns the n samples that arrive meanwhile as times (n,) and readings (n, k),
        layout of :attr:`SensorSample.values`. A device that only takes one sample at a time
        implements it with :func:`exchange_by_sample`."""


def exchange_by_sample(device, joint_targets: np.ndarray, wait) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`ExoDevice.exchange` from the one-sample calls: write a row, ``wait()`` for the period's
    sample (a device-specific wait: a deadline, a packet), read it; n times."""
    targets = np.asarray(joint_targets, float)
    t, rows = np.empty(len(targets)), []
    for i, row in enumerate(targets):
        device.write(row)
        wait()
        sample = device.read()
        t[i] = sample.t
        rows.append(np.asarray(sample.values, float))
    return t, np.array(rows)
