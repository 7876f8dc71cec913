"""Muscle fatigue: the three-compartment controller model with rest recovery (3CC-r).

Each muscle's motor units are split into active M_A, resting M_R and fatigued M_F fractions (summing to
1). A target load TL (the desired activation) recruits resting units through a proportional controller
C; active units fatigue at rate F, fatigued units recover at rate R, r times faster at rest (TL = 0):

    C = L_D·(TL − M_A)        if M_A < TL and M_R > TL − M_A
        L_D·M_R               if M_A < TL and M_R ≤ TL − M_A
        L_R·(TL − M_A)        if M_A ≥ TL
    Ṁ_A = C − F·M_A,   Ṁ_R = −C + R_r·M_F,   Ṁ_F = F·M_A − R_r·M_F,   R_r = r·R at rest, else R

and the activation the muscle actually gets is M_A. Constants: F = 0.00912 s⁻¹, R = 9.4e−5 s⁻¹, r = 150
(MyoSuite's values); L_D = L_R = 10 s⁻¹. Integrated with explicit Euler (stable for
L·dt < 1) and renormalized so the fractions stay in [0, 1] and sum to 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exo_hri_bench.validation import bounded, check_bounds


@dataclass(frozen=True)
class FatigueConfig:
    # Rates in 1/s. The gains' bound keeps L·dt < 1 at the 5 ms step (the plant refuses more); the rates'
    # bound is far above any fitted value (F ≈ 0.01, R ≈ 1e-4 /s).
    fatigue_rate: float = bounded(0.00912, 0.0, 1.0, "1/s", low_open=True)  # F
    recovery_rate: float = bounded(9.4e-5, 0.0, 1.0, "1/s", low_open=True)  # R
    rest_recovery_factor: float = bounded(150.0, 0.0, 1000.0, low_open=True)  # r
    develop_gain: float = bounded(10.0, 0.0, 100.0, "1/s", low_open=True)  # L_D
    relax_gain: float = bounded(10.0, 0.0, 100.0, "1/s", low_open=True)  # L_R

    def __post_init__(self) -> None:
        check_bounds(self)


class MuscleFatigue:
    """3CC-r state for ``n`` muscles: the compiled plant (csrc/plant.c) integrates the equations above
    on these arrays in place, turning each step's target loads into the activations delivered."""

    def __init__(self, n: int, config: FatigueConfig | None = None) -> None:
        self.config = config or FatigueConfig()
        self.n = n
        self.reset()

    def reset(self) -> None:
        self.active = np.zeros(self.n)
        self.resting = np.ones(self.n)
        self.fatigued = np.zeros(self.n)

    @property
    def capacity(self) -> np.ndarray:
        """The largest activation each muscle can reach now (active + resting units)."""
        return self.active + self.resting
