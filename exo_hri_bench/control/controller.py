"""The exo's controller: the iCPG at the sensor rate, its Fourier references as the four motors'
position commands, and the Pinocchio estimator's HRI torque and energy (eq. 3) from the samples.

The controller reaches the exoskeleton only through :class:`~exo_hri_bench.device.protocol.ExoDevice`
(its block call, ``exchange``), so the same object drives the simulated device, a networked one or a
replayed recording. A period is :meth:`IcpgController.plan` then :meth:`IcpgController.execute`; what a
simulation needs between the two — the cadence its simulated user perceives, the treadmill — and
its ground truth are the episode's business (:mod:`exo_hri_bench.control.episode`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from exo_hri_bench.device.protocol import ExoDevice
from exo_hri_bench.estimation.exo_dynamics import ExoDynamics
from exo_hri_bench.estimation.inverse_dynamics import InverseDynamicsEstimator
from exo_hri_bench.estimation.sensors import SensorConfig
from exo_hri_bench.icpg.agent import AGENT_DT_S
from exo_hri_bench.icpg.cpg import ICPG, ICPGParams
from exo_hri_bench.icpg.targets import fourier_to_exo_targets
from exo_hri_bench.validation import ConfigError


@dataclass
class Plan:
    """One period as the controller plans it: the iCPG's rollout (``omega``, ``rho``, ``omega_ddot``,
    ``references`` per sensor period) and the joint commands ``q_ref`` (n, 4) made from it."""

    e_eff: float
    roll: dict
    q_ref: np.ndarray

    @property
    def omega(self) -> np.ndarray:
        return self.roll["omega"]


@dataclass
class Period:
    """One period as the controller lived it: its plan, the samples (times (n,), readings (n, k)),
    the estimator's τ̂_HRI (n, 4) and per-joint energy (n, 4) at each, and the wall times (s) of its
    three parts: planning, the device's exchange, and estimating from the samples."""

    plan: Plan
    t: np.ndarray
    values: np.ndarray
    tau_est: np.ndarray
    energy: np.ndarray
    plan_s: float = 0.0
    exchange_s: float = 0.0
    estimate_s: float = 0.0


class IcpgController:
    """iCPG + estimator for one wearer's body, at the sensor rate of ``sensors``."""

    def __init__(self, body, sensors: SensorConfig, icpg: ICPGParams, floating: bool) -> None:
        self.dt = sensors.dt
        self.ticks_per_agent_step = round(AGENT_DT_S / self.dt)
        if abs(self.ticks_per_agent_step * self.dt - AGENT_DT_S) > 1e-9:
            raise ConfigError(f"sensor period {self.dt} s must divide the agent period {AGENT_DT_S} s")
        self.estimator = InverseDynamicsEstimator(ExoDynamics(body, floating=floating), sensors)
        self.cpg = ICPG(icpg.replace(dt=self.dt))  # the device's controller runs at the sensor rate

    def reset(self) -> tuple[np.ndarray, np.ndarray]:
        """Restart the iCPG and the estimator; the joint angles and velocities (rad, rad/s) of the gait's
        start, where the exo should stand when the first period begins."""
        self.cpg.reset()
        self.estimator.reset()
        return (fourier_to_exo_targets(self.cpg.joint_references()),
                fourier_to_exo_targets(self.cpg.joint_reference_velocities()))

    def plan(self, e_eff: float, n: int) -> Plan:
        """Roll the iCPG ``n`` sensor periods with E_eff = ``e_eff`` and make the joint commands."""
        roll = self.cpg.rollout(e_eff, n, references=True)
        return Plan(e_eff, roll, fourier_to_exo_targets(roll["references"]))

    def execute(self, device: ExoDevice, plan: Plan, plan_s: float = 0.0) -> Period:
        """Command ``plan`` on ``device`` and estimate the interaction from the samples it returns."""
        t0 = time.perf_counter()
        t, values = device.exchange(plan.q_ref)
        t1 = time.perf_counter()
        tau_est, _, energy = self.estimator.update_block(t, values)
        return Period(plan, t, values, tau_est, energy, plan_s, t1 - t0, time.perf_counter() - t1)
