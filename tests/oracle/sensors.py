"""The sensor readings (csrc/sensors.c) in numpy: reading = true + σ·z for the block's standard
normals z, plus the motor-torque gain error, then the encoders' quantization round(q / step)·step
(half to even). The same operations in the same order as C, so they agree to the bit."""

from __future__ import annotations

import numpy as np

from exo_hri_bench.estimation.sensors import SensorConfig


def sigma(c: SensorConfig) -> np.ndarray:
    """Noise σ per reading column: q (4), motor torque (4), IMU tilt, rate and accelerations."""
    return np.array([c.encoder_noise_rad] * 4 + [c.torque_noise_nm] * 4
                    + [c.tilt_noise_rad, c.gyro_noise_rad_s, c.accel_noise_m_s2, c.accel_noise_m_s2])


def measure(c: SensorConfig, true_values: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Readings for true values (n, width) and the normals ``z`` (n, width) drawn for them."""
    out = sigma(c)[: true_values.shape[1]] * z + true_values
    if c.torque_gain_error:
        out[:, 4:8] += c.torque_gain_error * true_values[:, 4:8]
    if c.encoder_step_rad:
        out[:, :4] = np.rint(out[:, :4] / c.encoder_step_rad) * c.encoder_step_rad
    return out
