"""Interaction torque estimated the way a device would: inverse dynamics of the exo (paper eq. 1).

    τ̂_HRI = M(q)q̈ + C(q, q̇)q̇ + G(q) − τ_motor + b·q̇          (exo joints)

with the exo's Pinocchio model (:mod:`exo_hri_bench.dynamics`), ``b`` the joint damping Pinocchio's
``rnea`` leaves out, and q̇, q̈ from a causal Kalman differentiator (:mod:`exo_hri_bench.filters`)
over the encoder samples; the hip module's pitch comes from the IMU tilt through the same filter
and its linear acceleration from the IMU accelerometer. Only sensor samples enter: the estimator
never reads the simulator's accelerations or forces.

What else inverse dynamics picks up: the simulator's exo joints also feel joint-limit (hard-stop)
constraint forces, and a real device friction and model error. In this benchmark the exo has no
friction loss, and trials keep the joints inside their limits (the nominal gait uses 0–70° of a
0–110° knee range), so the residual is sensor noise, filter lag and — when configured — model
mismatch; a hard-stop event would show up as estimated interaction torque, as it would on a device.
The estimator's model has no ankle-foot orthosis (its passive joint has no encoder): with
``SceneConfig(afo=True)`` the orthosis's mass and spring appear as model error.

Faults raise :class:`SensorFault` (a ``ValueError``): a non-finite sample, a time that does not
advance, or a gap longer than ``SensorConfig.timeout_s``. The estimator's state is untouched by a
rejected sample, so a caller can skip it and carry on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exo_hri_bench.dynamics import ExoDynamics
from exo_hri_bench.filters import ConstantAccelerationFilter
from exo_hri_bench.sensors import SensorConfig, SensorSample
from exo_hri_bench.validation import require_positive


class SensorFault(ValueError):
    """A sensor sample the estimator refuses; the message says what is wrong."""


@dataclass(frozen=True)
class FilterConfig:
    """Kalman differentiator tuning: white-jerk spectral densities ((rad/s³)²·s) and the floor on
    the measurement variance used when a sensor is noise-free (so the filter stays defined)."""

    joint_jerk_psd: float = 2e4
    pitch_jerk_psd: float = 2e3
    min_measurement_var: float = 1e-10

    def __post_init__(self) -> None:
        require_positive(self, "joint_jerk_psd", "pitch_jerk_psd", "min_measurement_var")


@dataclass
class Estimate:
    """One estimator output: time, τ̂_HRI per joint (N·m, order cpg.JOINTS), filtered q̇ (rad/s), and the
    streamed interaction energy per joint and in total (J, eq. 3)."""

    t: float
    torque: np.ndarray
    velocity: np.ndarray
    energy: np.ndarray
    energy_total: float


class InverseDynamicsEstimator:
    """Streams τ̂_HRI and E(t) from exo sensor samples, one update per sample.

    The per-sample work is a handful of array operations: every filter channel (four joints, and the
    hip module's pitch when it floats) lives in one block-diagonal state-space model, and fixed
    matrices gather the filtered state and the IMU's accelerometer into Pinocchio's (q, q̇, q̈).
    """

    name = "inverse_dynamics"

    def __init__(self, dynamics: ExoDynamics, sensors: SensorConfig, filters: FilterConfig | None = None) -> None:
        self.dynamics = dynamics
        self.sensors = sensors
        self.filters = f = filters or FilterConfig()
        var_q = max(sensors.encoder_noise_rad**2 + sensors.encoder_step_rad**2 / 12.0, f.min_measurement_var)
        var_p = max(sensors.tilt_noise_rad**2, f.min_measurement_var)
        # Channels: (filter, index of its measurement in SensorSample.values, DOF in the dynamics).
        channels = [(ConstantAccelerationFilter(1, sensors.dt, f.joint_jerk_psd, var_q), j, int(dof))
                    for j, dof in enumerate(dynamics.joint_dofs)]
        self.n_values = 8
        if dynamics.floating:
            channels.append((ConstantAccelerationFilter(1, sensors.dt, f.pitch_jerk_psd, var_p), 8, 2))
            self.n_values = 12
        n, nv = len(channels), dynamics.nv
        self._A = np.zeros((3 * n, 3 * n))
        self._K = np.zeros((3 * n, self.n_values))
        self._init = np.zeros((3 * n, self.n_values))
        gather = np.zeros((3 * nv, 3 * n))  # (q, v, a) of the dynamics from the filter state
        accel = np.zeros((3 * nv, self.n_values))
        for c, (filt, meas, dof) in enumerate(channels):
            blk = slice(3 * c, 3 * c + 3)
            self._A[blk, blk] = filt._FmKHF
            self._K[blk, meas] = filt.gain
            self._init[3 * c, meas] = 1.0
            for j in range(3):
                gather[j * nv + dof, 3 * c + j] = 1.0
        if dynamics.floating:  # IMU linear acceleration → q̈ of root_x, root_z
            accel[2 * nv + 0, 10] = 1.0
            accel[2 * nv + 1, 11] = 1.0
        self._gather, self._accel, self._nv = gather, accel, nv
        jd = dynamics.joint_dofs
        self._select = np.zeros((4, nv))
        self._select[np.arange(4), jd] = 1.0
        # τ̂ = S·rnea + damping·q̇ − τ_motor, with q̇ read from the gathered (q, v, a) vector
        self._passive = np.zeros((4, 3 * nv))
        self._passive[np.arange(4), nv + jd] = dynamics.damping[jd]
        self._velocity = np.zeros((4, 3 * nv))
        self._velocity[np.arange(4), nv + jd] = 1.0
        self._pin, self._model, self._data = dynamics._pin, dynamics.model, dynamics.data
        self.reset()

    def reset(self) -> None:
        self._x: np.ndarray | None = None
        self._t: float | None = None
        self._energy = np.zeros(4)
        self._last_power = np.zeros(4)

    def _fault(self, s: SensorSample) -> SensorFault:
        """The precise complaint about a sample that failed the fast checks."""
        names = ("encoder angles", "motor torques", "IMU")
        for k, name in enumerate(names[: self.n_values // 4]):
            part = s.values[4 * k: 4 * k + 4]
            if not np.all(np.isfinite(part)):
                return SensorFault(f"sensor sample has non-finite {name}: {part!r}")
        return SensorFault(f"sensor sample time is not finite ({s.t!r})")

    def update(self, s: SensorSample) -> Estimate:
        vals, t = s.values, s.t
        if vals.shape != (self.n_values,):
            raise SensorFault(f"sensor sample needs {self.n_values} values (q, motor torque"
                              f"{', IMU' if self.n_values == 12 else ''}), got {vals.shape}")
        if not math.isfinite(vals.sum() + t):  # NaN or inf anywhere makes the sum non-finite
            raise self._fault(s)
        if self._t is None:
            x, dt = self._init @ vals, 0.0
        else:
            dt = t - self._t
            if not dt > 0.0:
                raise SensorFault(f"sensor time went backwards or repeated ({self._t} -> {t})")
            if dt > self.sensors.timeout_s:
                raise SensorFault(f"sensor gap of {dt * 1e3:.1f} ms exceeds the "
                                  f"{self.sensors.timeout_s * 1e3:.0f} ms timeout")
            x = self._A @ self._x + self._K @ vals
        qva = self._gather @ x + self._accel @ vals
        nv = self._nv
        rnea = self._pin.rnea(self._model, self._data, qva[:nv], qva[nv:2 * nv], qva[2 * nv:])
        tau = self._select @ rnea + self._passive @ qva - vals[4:8]
        vel = self._velocity @ qva
        power = tau * vel
        if self._x is not None:
            self._energy = self._energy + (power + self._last_power) * (0.5 * dt)
        self._x, self._t, self._last_power = x, t, power
        self.last_state = qva  # filtered (q, q̇, q̈) of the exo model, for feature-based estimators
        return Estimate(t, tau, vel, self._energy, float(self._energy.sum()))
