"""The nominal (normal) walking gait as an 8-harmonic Fourier series per joint.

Coefficients: the open-source Neo_Exos exoskeleton controller's gait table (its header of gait
coefficients), radians, with
``q(s) = a0 + Σ_k a_k cos(2πks) + b_k sin(2πks)`` and ``s`` the gait-cycle fraction in [0, 1).
Knee flexion is *negative* in this fit; the package keeps that convention for the exo's Fourier
references and converts where a model uses positive knee flexion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Neo_Exos gait table (hip).
HIP_A0 = 0.187072145486077
HIP_A = (0.308750228166298, -0.0301760062107781, 0.00505607355750842, 0.00159201009938250,
         -0.00281684827129251, 0.00129439626305321, -0.00504290840263287, 0.00382003697292678)
HIP_B = (-0.0917919985841033, -0.0229946587230083, 0.0228749586595578, -8.60002514422098e-05,
         0.00199416878210645, -0.00444905211999233, 0.00132143317171056, 0.000876821564775400)
# Neo_Exos gait table (knee).
KNEE_A0 = -0.475945721635276
KNEE_A = (0.0985635337735540, 0.278740647777703, 0.0286360377526829, 0.0250057934881560,
          0.0219855831069594, 0.000554154299564611, 0.00690268692893109, 0.000709369274812899)
KNEE_B = (0.408481929825363, -0.107510874156436, -0.0702907692220593, 0.0143563230603128,
          -0.00664071675999920, 0.0125278445195671, 0.0128800581276489, 0.00223652070388307)


@dataclass(frozen=True)
class FourierGait:
    """One joint's periodic trajectory: offset ``a0`` plus harmonics ``a[k-1], b[k-1]`` (radians)."""

    a0: float
    a: tuple[float, ...]
    b: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.a) != len(self.b) or not self.a:
            raise ValueError("FourierGait.a and FourierGait.b must be non-empty and of equal length")

    @property
    def n_harmonics(self) -> int:
        return len(self.a)

    def oscillation(self, phase: np.ndarray | float) -> np.ndarray:
        """Σ_k a_k cos(kφ) + b_k sin(kφ) at gait phase φ (radians), without the offset a0."""
        phi = np.asarray(phase, dtype=float)[..., None]
        k = np.arange(1, self.n_harmonics + 1)
        return (np.cos(k * phi) @ np.asarray(self.a)) + (np.sin(k * phi) @ np.asarray(self.b))

    def derivative(self, phase: np.ndarray | float) -> np.ndarray:
        """dq/dφ (rad per rad of phase): multiply by φ̇ for the joint velocity."""
        phi = np.asarray(phase, dtype=float)[..., None]
        k = np.arange(1, self.n_harmonics + 1)
        return (k * -np.sin(k * phi)) @ np.asarray(self.a) + (k * np.cos(k * phi)) @ np.asarray(self.b)

    def __call__(self, phase: np.ndarray | float) -> np.ndarray:
        """Joint angle (rad) at gait phase φ = 2πs."""
        return self.a0 + self.oscillation(phase)

    def peak_to_peak(self, samples: int = 2000) -> float:
        q = self(np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False))
        return float(q.max() - q.min())


HIP = FourierGait(HIP_A0, HIP_A, HIP_B)
KNEE = FourierGait(KNEE_A0, KNEE_A, KNEE_B)

#: Peak-to-peak hip excursion of the nominal gait in degrees (≈ 36.6°); the iCPG amplitude ρ is
#: expressed in these units, so ρ = A_ρ reproduces the nominal gait exactly.
NOMINAL_HIP_AMPLITUDE_DEG = float(np.degrees(HIP.peak_to_peak()))
