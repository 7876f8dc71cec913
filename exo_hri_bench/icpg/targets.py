"""From the iCPG's joint references (eq. 4, the gait fit's convention) to what the exo and the treadmill
are commanded: PD targets in the model's sign convention, and the belt speed that matches a gait."""

from __future__ import annotations

import math

import numpy as np

from exo_hri_bench.icpg.gait import NOMINAL_HIP_AMPLITUDE_DEG

#: Exo joint sign between the gait fit (knee flexion negative, gait.py) and the model (flexion positive).
FIT_TO_MODEL_SIGN = np.array([1.0, 1.0, -1.0, -1.0])


def fourier_to_exo_targets(q_fit: np.ndarray) -> np.ndarray:
    """Gait-fit joint angles (order joints.JOINTS) to exo PD targets in the model's convention."""
    return FIT_TO_MODEL_SIGN * q_fit


def walking_speed(leg_length_m: float, omega_rad_s: float, rho_deg: float = NOMINAL_HIP_AMPLITUDE_DEG) -> float:
    """Treadmill speed (m/s) matching a gait: two steps per cycle, each 2·L·sin(excursion / 2)."""
    step = 2.0 * leg_length_m * math.sin(math.radians(rho_deg) / 2.0)
    return 2.0 * step * omega_rad_s / (2.0 * math.pi)
