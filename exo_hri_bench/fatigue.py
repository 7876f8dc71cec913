"""Muscle fatigue: the three-compartment controller model with rest recovery (3CC-r).

Each muscle's motor units are split into active M_A, resting M_R and fatigued M_F fractions (summing to
1). A target load TL (the desired activation) recruits resting units through a proportional controller
C; active units fatigue at rate F, fatigued units recover at rate R, r times faster at rest (TL = 0):

    C = L_D·(TL − M_A)        if M_A < TL and M_R > TL − M_A
        L_D·M_R               if M_A < TL and M_R ≤ TL − M_A
        L_R·(TL − M_A)        if M_A ≥ TL
    Ṁ_A = C − F·M_A,   Ṁ_R = −C + R_r·M_F,   Ṁ_F = F·M_A − R_r·M_F,   R_r = r·R at rest, else R

and the activation the muscle actually gets is M_A. Constants: F = 0.00912 s⁻¹, R = 9.4e−5 s⁻¹, r = 150
(MyoSuite's values, REFERENCE.md §5); L_D = L_R = 10 s⁻¹. Integrated with explicit Euler (stable for
L·dt < 1) and renormalized so the fractions stay in [0, 1] and sum to 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exo_hri_bench.validation import require_positive


@dataclass(frozen=True)
class FatigueConfig:
    fatigue_rate: float = 0.00912  # F (1/s)
    recovery_rate: float = 9.4e-5  # R (1/s)
    rest_recovery_factor: float = 150.0  # r
    develop_gain: float = 10.0  # L_D (1/s)
    relax_gain: float = 10.0  # L_R (1/s)

    def __post_init__(self) -> None:
        require_positive(self, "fatigue_rate", "recovery_rate", "rest_recovery_factor", "develop_gain", "relax_gain")


class MuscleFatigue:
    """3CC-r state for ``n`` muscles; :meth:`step` turns target loads into delivered activations."""

    def __init__(self, n: int, config: FatigueConfig | None = None) -> None:
        self.config = config or FatigueConfig()
        self.n = n
        self.reset()

    def reset(self) -> None:
        self.active = np.zeros(self.n)
        self.resting = np.ones(self.n)
        self.fatigued = np.zeros(self.n)

    def step(self, target: np.ndarray, dt: float) -> np.ndarray:
        """Advance ``dt`` seconds under target loads in [0, 1]; returns the active fraction M_A."""
        c = self.config
        if max(c.develop_gain, c.relax_gain) * dt >= 1.0:
            raise ValueError(f"MuscleFatigue.step: dt = {dt} s is too long for gains of {c.develop_gain} /s")
        tl = np.clip(target, 0.0, 1.0)
        ma, mr, mf = self.active, self.resting, self.fatigued
        need = tl - ma
        ctrl = np.where(need > 0, c.develop_gain * np.minimum(need, mr), c.relax_gain * need)
        rr = np.where(tl <= 0.0, c.rest_recovery_factor * c.recovery_rate, c.recovery_rate)
        ma = ma + dt * (ctrl - c.fatigue_rate * ma)
        mr = mr + dt * (-ctrl + rr * mf)
        mf = mf + dt * (c.fatigue_rate * self.active - rr * mf)
        ma, mr, mf = np.clip(ma, 0, 1), np.clip(mr, 0, 1), np.clip(mf, 0, 1)
        total = ma + mr + mf
        self.active, self.resting, self.fatigued = ma / total, mr / total, mf / total
        return self.active.copy()

    @property
    def capacity(self) -> np.ndarray:
        """The largest activation each muscle can reach now (active + resting units)."""
        return self.active + self.resting
