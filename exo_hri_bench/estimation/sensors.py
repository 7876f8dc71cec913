"""What a real Indego senses, synthesized from the simulator with noise and quantization models.

Joint encoders (hip and knee angles), motor torque from current, and an IMU on the hip module
(tilt, pitch rate, linear acceleration after the device's own fusion) — the FDA 510(k) summary K152416 lists joint
angles, gyros and accelerometers. The sampling rate is 200 Hz by default (the Indego research
logging rate of published research data). Noise levels are **assumptions** of a typical 14-bit absolute
encoder, a current-sensed motor torque and a MEMS IMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exo_hri_bench import native
from exo_hri_bench.validation import ConfigError, bounded, check_bounds


@dataclass(frozen=True)
class SensorConfig:
    """Sampling, noise (1 σ) and quantization of the exo's sensors."""

    #: Sample rate; Indego's controller samples at 200 Hz.
    rate_hz: float = bounded(200.0, 10.0, 10_000.0, "Hz")
    #: Encoder resolution in bits per revolution; 0 means no quantization.
    encoder_bits: int = bounded(14, 0, 32, integer=True)
    #: Noise bounds (1 σ) reach far beyond any real sensor: a test of robustness, not of realism.
    encoder_noise_rad: float = bounded(2e-4, 0.0, 0.1, "rad")
    #: Motor torque from current: noise (N·m) and a gain error (fraction, e.g. 0.02 = 2 %).
    torque_noise_nm: float = bounded(0.3, 0.0, 10.0, "N·m")
    torque_gain_error: float = bounded(0.0, -0.5, 0.5)
    tilt_noise_rad: float = bounded(2e-3, 0.0, 0.1, "rad")
    gyro_noise_rad_s: float = bounded(5e-3, 0.0, 1.0, "rad/s")
    accel_noise_m_s2: float = bounded(0.05, 0.0, 10.0, "m/s²")
    #: A gap between samples longer than this is a fault (s).
    timeout_s: float = bounded(0.05, 0.0, 1.0, "s", low_open=True)

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.timeout_s <= 1.0 / self.rate_hz:
            raise ConfigError("SensorConfig.timeout_s must exceed one sample period")

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def encoder_step_rad(self) -> float:
        return 0.0 if self.encoder_bits == 0 else 2.0 * math.pi / 2**self.encoder_bits

    @classmethod
    def noise_free(cls, rate_hz: float = 200.0) -> SensorConfig:
        return cls(rate_hz=rate_hz, encoder_bits=0, encoder_noise_rad=0.0, torque_noise_nm=0.0, tilt_noise_rad=0.0,
                   gyro_noise_rad_s=0.0, accel_noise_m_s2=0.0)

    @classmethod
    def realistic(cls, rate_hz: float = 200.0) -> SensorConfig:
        return cls(rate_hz=rate_hz)


class SensorSample:
    """One sample at time ``t`` (s). Joint arrays follow :data:`exo_hri_bench.joints.JOINTS`; ``base`` is
    the IMU's (pitch rad, pitch rate rad/s, ẍ m/s², z̈ m/s²) or ``None`` for a fixed hip module.

    The readings are stored in one flat array, :attr:`values` = (q[4], motor_torque[4], base[4]?), so
    a 200 Hz consumer touches a single buffer; ``q``, ``motor_torque`` and ``base`` are views of it.
    """

    __slots__ = ("t", "values")

    def __init__(self, t: float, q, motor_torque, base=None) -> None:
        self.t = float(t)
        parts = [np.asarray(q, float).ravel(), np.asarray(motor_torque, float).ravel()]
        if base is not None:
            parts.append(np.asarray(base, float).ravel())
        self.values = np.concatenate(parts)

    @property
    def q(self) -> np.ndarray:
        return self.values[0:4]

    @property
    def motor_torque(self) -> np.ndarray:
        return self.values[4:8]

    @property
    def base(self) -> np.ndarray | None:
        return self.values[8:12] if self.values.size > 8 else None

    def __repr__(self) -> str:
        return f"SensorSample(t={self.t}, values={self.values!r})"


class SensorModel:
    """Turns true quantities into sensor readings; all noise from the generator it is given."""

    def __init__(self, config: SensorConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        c = config
        self._sigma = np.array([c.encoder_noise_rad] * 4 + [c.torque_noise_nm] * 4
                               + [c.tilt_noise_rad, c.gyro_noise_rad_s, c.accel_noise_m_s2, c.accel_noise_m_s2])
        self._noisy = [bool(self._sigma[:w].any()) for w in range(len(self._sigma) + 1)]  # per row width
        self._step = float(c.encoder_step_rad)
        self._gain, self._sigma_ref = float(c.torque_gain_error), native.ref(self._sigma)  # the C call's, made once

    def sample(self, t: float, q: np.ndarray, motor_torque: np.ndarray, base: np.ndarray | None = None
               ) -> SensorSample:
        parts = [q, motor_torque] if base is None else [q, motor_torque, base]
        out = SensorSample.__new__(SensorSample)
        out.t, out.values = float(t), self.measure(np.concatenate(parts)[None])[0]
        return out

    def measure(self, true_values: np.ndarray) -> np.ndarray:
        """Readings for true values of shape (n, 8) or (n, 12) — rows (q[4], motor torque[4], IMU[4]?),
        the layout of :attr:`SensorSample.values`. One draw of (n, width) normals per call, so a block
        of samples and the same samples one by one see the same noise."""
        n, width = true_values.shape
        # a noise-free column reads true + 0·0: no draw, and the same C call (csrc/sensors.c)
        z = self.rng.standard_normal((n, width)) if self._noisy[width] else np.zeros((n, width))
        ref = native.ref
        native.LIB.exo_measure(n, width, ref(np.ascontiguousarray(true_values, float)), self._sigma_ref,
                               self._gain, self._step, ref(z))
        return z
