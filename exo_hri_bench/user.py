"""A simulated user who acts through their muscles.

The user has a desired gait (the nominal gait at their own desired frequency, phase-locked to where
they start) and asks for joint torques that pull their legs toward it (a PD law with an effort gain).
Muscle excitations come from a muscle-redundancy solve at a physiological rate: bounded least
squares ``min ‖R F u − τ_des‖² + λ‖u‖²`` over ``u ∈ [0, 1]``, with ``R`` the current moment arms and
``F`` the muscles' active force capacity (F_max × strength), so a weak user truly cannot produce what
a strong one can. Excitations reach the muscles after a neural delay.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from exo_hri_bench.gait import HIP, KNEE
from exo_hri_bench.model.physics import HUMAN_JOINT_ORDER
from exo_hri_bench.validation import require_nonnegative, require_positive


@dataclass(frozen=True)
class IntentConfig:
    """How the user acts. Gains and rates are assumptions."""

    #: Desired gait frequency (rad/s of gait phase).
    desired_frequency: float = 1.8
    #: PD gains of the desired joint torque (N·m/rad, N·m·s/rad), scaled by ``effort``.
    kp: float = 60.0
    kd: float = 4.0
    effort: float = 1.0
    #: Rate of the muscle-redundancy solve (Hz) and neural delay (s).
    rate_hz: float = 100.0
    neural_delay_s: float = 0.02
    #: Regularization λ of the activation effort.
    effort_weight: float = 1e-2

    def __post_init__(self) -> None:
        require_positive(self, "desired_frequency", "rate_hz")
        require_nonnegative(self, "kp", "kd", "effort", "neural_delay_s", "effort_weight")


class GaitIntentUser:
    """Computes the user's muscle excitations from their desired gait; call :meth:`control` each step."""

    def __init__(self, physics, config: IntentConfig | None = None, phase: float = 0.0) -> None:
        self.config = config or IntentConfig()
        self._phys = physics
        m = physics.model
        dt = float(m.opt.timestep)
        self._every = max(1, round(1.0 / (self.config.rate_hz * dt)))
        self._delay = deque([np.zeros(len(physics.muscle_names))] * (1 + round(self.config.neural_delay_s / dt)))
        self._phase = phase
        self._dt = dt
        self._k = 0
        idx = physics._idx
        self._capacity = np.array(m.actuator_gainprm[idx.muscles, 2])  # active F_max × strength (N)
        n = len(physics.muscle_names)
        self._left = np.array([name.startswith("left_") for name in physics.muscle_names])
        self._reg = np.sqrt(self.config.effort_weight) * np.eye(n // 2)
        self.desired_torque = np.zeros(len(HUMAN_JOINT_ORDER))
        self._excitation = np.zeros(n)

    def desired_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Desired human joint angles and velocities (order HUMAN_JOINT_ORDER; knee flexion positive)."""
        w = self.config.desired_frequency
        out_q, out_v = [], []
        for offset in (0.0, np.pi):  # left, right
            phi = self._phase + offset
            dq_h = _derivative(HIP, phi) * w
            dq_k = _derivative(KNEE, phi) * w
            out_q += [float(HIP(phi)), -float(KNEE(phi)), 0.0]
            out_v += [dq_h, -dq_k, 0.0]
        return np.array(out_q), np.array(out_v)

    def control(self) -> None:
        """Advance the user's clock one physics step and write (delayed) excitations."""
        c, ph = self.config, self._phys
        if self._k % self._every == 0:
            q_d, v_d = self.desired_angles()
            q, v = ph.human_joint_angles(), ph.human_joint_velocities()
            self.desired_torque = c.effort * (c.kp * (q_d - q) + c.kd * (v_d - v))
            self._excitation = self._solve(self.desired_torque)
        self._delay.append(self._excitation)
        ph.set_muscle_excitations(self._delay.popleft())
        self._phase += c.desired_frequency * self._dt
        self._k += 1

    def _solve(self, tau: np.ndarray) -> np.ndarray:
        arms = self._phys.muscle_moment_arms()  # (18, 6), torque per N of pull
        u = np.zeros(len(self._capacity))
        for side, legs in ((0, self._left), (1, ~self._left)):
            A = arms[legs][:, 3 * side: 3 * side + 3].T * self._capacity[legs]  # (3, 9)
            A_aug = np.vstack([A, self._reg * np.max(np.abs(A))])
            b_aug = np.concatenate([tau[3 * side: 3 * side + 3], np.zeros(legs.sum())])
            u[legs] = lsq_linear(A_aug, b_aug, bounds=(0.0, 1.0), method="bvls").x
        return u


def _derivative(gait, phase: float) -> float:
    k = np.arange(1, gait.n_harmonics + 1)
    return float(np.sum(k * (-np.asarray(gait.a) * np.sin(k * phase) + np.asarray(gait.b) * np.cos(k * phase))))
