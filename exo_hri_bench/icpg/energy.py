"""HRI energy (paper eq. 3), moving averages, and the interaction step detector (eq. 13).

Pure, simulator-free building blocks. ``E_i(t) = ∫ τ_HRI,i q̇_i dt`` is integrated with the
trapezoidal rule; the total energy is the sum over joints. Everything streams (one update per
sample) so the same code serves offline analysis, the envs, and a device.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


def interaction_power(tau: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Per-joint interaction power τ·q̇ (W)."""
    return np.asarray(tau, float) * np.asarray(qdot, float)


def cumulative_energy(tau: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
    """E_i(t_k) for samples ``tau[k, i]``, ``qdot[k, i]`` at spacing ``dt`` (J); E(t_0) = 0.

    Trapezoidal rule, the same as :class:`EnergyIntegrator` applied sample by sample.
    """
    p = interaction_power(tau, qdot)
    if p.ndim == 1:
        p = p[:, None]
    out = np.zeros_like(p)
    out[1:] = np.cumsum(0.5 * (p[1:] + p[:-1]) * dt, axis=0)
    return out


def continue_energy(power: np.ndarray, last_power: np.ndarray, energy: np.ndarray, dt) -> np.ndarray:
    """Streamed trapezoidal energy over a block: E after each of ``power``'s n rows (J), continuing
    from ``energy`` whose last sample had ``last_power``; ``dt`` a scalar or the n spacings (s).

    The sums run sequentially from ``energy``, the same additions in the same order as adding the
    samples one by one, so a block and a stream agree bit for bit."""
    power = np.asarray(power, float)
    n = len(power)
    out = np.empty((n + 1,) + power.shape[1:])  # [energy, increments...] summed in place from the start
    out[0] = energy
    np.add(power[:1], last_power, out=out[1:2])  # p_k + p_{k-1}
    np.add(power[1:], power[:-1], out=out[2:])
    half = 0.5 * np.asarray(dt, float)
    out[1:] *= half[:, None] if half.ndim == 1 and power.ndim == 2 else half
    return np.cumsum(out, axis=0, out=out)[1:]


class EnergyIntegrator:
    """Streaming trapezoidal integral of τ·q̇ per joint."""

    def __init__(self, n_joints: int) -> None:
        self.n_joints = n_joints
        self.reset()

    def reset(self) -> None:
        self.per_joint = np.zeros(self.n_joints)
        self._last_power: np.ndarray | None = None

    @property
    def total(self) -> float:
        """E(t), the sum of the joints' interaction energies (J)."""
        return float(self.per_joint.sum())

    def update(self, tau: np.ndarray, qdot: np.ndarray, dt: float) -> float:
        """Add one sample taken ``dt`` seconds after the previous one; returns the total (J)."""
        if not dt >= 0.0:
            raise ValueError(f"EnergyIntegrator.update: dt must be >= 0 (got {dt!r})")
        p = interaction_power(tau, qdot)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"EnergyIntegrator.update: non-finite torque or velocity sample {p!r}")
        if self._last_power is not None:
            self.per_joint = self.per_joint + 0.5 * (p + self._last_power) * dt
        self._last_power = p
        return self.total


class MovingAverage:
    """Mean of the last ``window`` samples (fewer until the window fills), O(1) per update."""

    def __init__(self, window: int) -> None:
        if window < 1:
            raise ValueError(f"MovingAverage.window must be >= 1 (got {window})")
        self.window = int(window)
        self.reset()

    def reset(self, value: float | None = None) -> None:
        self._buf: deque[float] = deque(maxlen=self.window)
        self._sum = 0.0
        if value is not None:
            self.update(value)

    def update(self, value: float) -> float:
        if len(self._buf) == self.window:
            self._sum -= self._buf[0]
        self._buf.append(float(value))
        self._sum += float(value)
        return self.value

    @property
    def value(self) -> float:
        return self._sum / len(self._buf) if self._buf else math.nan


class DelayLine:
    """Returns the value pushed ``delay`` samples ago (the oldest available before it fills)."""

    def __init__(self, delay: int, initial: float = 0.0) -> None:
        if delay < 0:
            raise ValueError(f"DelayLine.delay must be >= 0 (got {delay})")
        self.delay = int(delay)
        self.reset(initial)

    def reset(self, initial: float = 0.0) -> None:
        self._buf: deque[float] = deque([float(initial)] * (self.delay + 1), maxlen=self.delay + 1)

    def push(self, value: float) -> float:
        """Insert the newest sample and return the one ``delay`` samples older."""
        self._buf.append(float(value))
        return self._buf[0]

    def extend(self, values) -> None:
        """Insert several samples, oldest first (as many :meth:`push` calls)."""
        self._buf.extend(np.asarray(values, float).tolist())

    @property
    def delayed(self) -> float:
        return self._buf[0]

    def at_lag(self, lag: float) -> float:
        """The value ``lag`` samples before the newest (fractional: interpolated linearly; capped at
        the line's delay)."""
        lag = min(max(float(lag), 0.0), float(self.delay))
        whole = int(lag)
        frac = lag - whole
        newer = self._buf[-1 - whole]
        return newer if frac == 0.0 else newer + frac * (self._buf[-2 - whole] - newer)

    @property
    def newest(self) -> float:
        return self._buf[-1]


class StepDetector:
    """Paper eq. (13): a step is ``E(t) − E(t − τ_E) > ε_E``, sampled at ``dt``.

    With ``cycles > 0`` the delay is phase-locked to the gait: τ_E = ``cycles`` · 2π/ω(t), ω the
    controller's current frequency (:meth:`jump_at`). Why: a relaxed user's limbs, moved by the exo,
    trade energy with it through the cuffs within every gait cycle (several J over a fraction of a
    cycle on the physics tasks), which buries a push at any fixed window shorter than a cycle; over
    exactly one cycle that periodic exchange cancels and what remains is the user's own work
    (docs/calibration.md). E(t − τ_E) is interpolated linearly between samples; before the history
    covers τ_E the oldest sample stands in, as for the fixed delay.
    """

    #: The lowest ω the phase-locked delay follows (rad/s); slower gaits use its period. It sizes the
    #: history: ``cycles`` · 2π/0.5 s.
    OMEGA_FLOOR = 0.5

    def __init__(self, delay_s: float, threshold_j: float, dt: float, cycles: float = 0.0) -> None:
        if not delay_s >= 0 or not dt > 0 or not cycles >= 0:
            raise ValueError(f"StepDetector needs delay_s >= 0, dt > 0, cycles >= 0 (got {delay_s}, {dt}, {cycles})")
        self.threshold_j = float(threshold_j)
        self.dt, self.cycles = float(dt), float(cycles)
        size = math.ceil(cycles * 2 * math.pi / self.OMEGA_FLOOR / dt) if cycles > 0 else round(delay_s / dt)
        self._line = DelayLine(size)

    def reset(self, energy: float = 0.0) -> None:
        self._line.reset(energy)

    def update(self, energy: float) -> float:
        """Push E(t); returns the fixed-delay jump E(t) − E(t − τ_E) (J)."""
        return float(energy) - self._line.push(energy)

    def update_block(self, energies) -> None:
        """Push E at several samples, oldest first (read the jump with :attr:`jump` or :meth:`jump_at`)."""
        self._line.extend(energies)

    @property
    def jump(self) -> float:
        """E(t) − E(t − τ_E) with the fixed delay (J); the phase-locked one needs ω: :meth:`jump_at`."""
        if self.cycles > 0:
            raise ValueError("a phase-locked StepDetector's jump depends on ω: call jump_at(omega)")
        return self._line.newest - self._line.delayed

    def jump_at(self, omega: float) -> float:
        """The jump for a gait at ``omega`` (rad/s): over ``cycles`` of its period when phase-locked,
        the fixed delay's otherwise (J)."""
        if self.cycles <= 0:
            return self._line.newest - self._line.delayed
        lag = self.cycles * 2 * math.pi / max(float(omega), self.OMEGA_FLOOR) / self.dt  # samples
        return self._line.newest - self._line.at_lag(lag)

    def detected_at(self, omega: float) -> bool:
        return self.jump_at(omega) > self.threshold_j

    @property
    def detected(self) -> bool:
        return self.jump > self.threshold_j
