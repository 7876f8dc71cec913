"""Causal differentiation of sampled signals: a steady-state Kalman filter on a constant-acceleration
(white-jerk) model, one independent channel per signal, vectorized across channels.

For each channel the state is (x, ẋ, ẍ) with ``x_{k+1} = F x_k + w``, ``w`` the discretized white jerk
of spectral density ``jerk_psd``, and the measurement ``x`` with variance ``measurement_var``. The
steady-state gain comes from the discrete algebraic Riccati equation (scipy), so each update is two
small matrix products — cheap enough for a 200 Hz loop in Python. The filter is causal: its
estimates lag the truth (the estimator benchmark measures the resulting lag of τ̂).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are


class ConstantAccelerationFilter:
    """Estimates position, velocity and acceleration of ``n`` channels from position samples."""

    def __init__(self, n: int, dt: float, jerk_psd: float, measurement_var: float) -> None:
        if not (dt > 0 and jerk_psd > 0 and measurement_var > 0):
            raise ValueError("ConstantAccelerationFilter needs dt, jerk_psd and measurement_var > 0")
        self.n, self.dt = n, dt
        F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        Q = jerk_psd * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                                 [dt**3 / 6, dt**2 / 2, dt]])
        H = np.array([[1.0, 0.0, 0.0]])
        P = solve_discrete_are(F.T, H.T, Q, np.array([[measurement_var]]))
        self.gain = (P @ H.T / (H @ P @ H.T + measurement_var)).ravel()  # (3,)
        #: x⁺ = transition · x + gain · z, with transition = (I − K H) F
        self.transition = (np.eye(3) - np.outer(self.gain, H)) @ F
        self.state: np.ndarray | None = None

    def reset(self) -> None:
        self.state = None

    def update(self, z: np.ndarray) -> np.ndarray:
        """Add one sample per channel; returns the (3, n) state estimate (x, ẋ, ẍ)."""
        if self.state is None:
            self.state = np.zeros((3, self.n))
            self.state[0] = z
        else:
            self.state = self.transition @ self.state + np.outer(self.gain, z)
        return self.state
