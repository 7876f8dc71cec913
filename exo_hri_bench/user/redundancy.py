"""Muscle redundancy: the excitations a user's nervous system picks for a desired joint torque.

Per leg, bounded regularized least squares

    min_u ‖R F u − τ‖² + λ s² ‖u‖²     subject to 0 ≤ u ≤ 1

with ``R`` the current moment arms (m), ``F`` each muscle's active force capacity *now* (N): F_max ×
strength × the force–length–velocity factor at the muscle's present length and velocity, from
MuJoCo's own muscle curve (``mju_muscleGain``), ``s`` the largest entry of ``R F`` (so λ is
scale-free) and ``u`` the excitations. The bounds are what make a weak user weak: a torque beyond
``R F`` at full excitation is simply not produced. Passive muscle forces are not compensated: the
solve sets the active torque the user adds to their body's passive dynamics.

In the device loop the solve runs in C (csrc/plant.c), as a small active set on the bounds that
only ever solves 3 × 3 systems (one per joint of the leg), warm-started from the last solve's set:
at 100 Hz, scipy's ``lsq_linear(method="bvls")`` costs ~20× more. This module's :meth:`solve` is
scipy's, for the users that act outside the compiled loop (the estimation probes' gait-following
user) and for the compiled loop when its active set runs out of rounds. The problem is strictly
convex (λ > 0), so both find the one optimum; the tests compare the active set's Python statement
(tests/oracle/redundancy.py) with scipy.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.optimize import lsq_linear


def bounded_least_squares(A: np.ndarray, b: np.ndarray, reg: float) -> np.ndarray:
    """``argmin ‖A u − b‖² + reg·‖u‖²`` over ``0 ≤ u ≤ 1`` (``reg > 0``): scipy's bounded-variable
    least squares on the problem augmented with ``√reg · I``."""
    n = A.shape[1]
    aug = np.vstack([A, np.sqrt(reg) * np.eye(n)])
    return lsq_linear(aug, np.concatenate([b, np.zeros(n)]), bounds=(0.0, 1.0), method="bvls").x


class MuscleRedundancySolver:
    """Excitations for desired joint torques, one bounded least-squares problem per leg."""

    def __init__(self, physics, effort_weight: float) -> None:
        self._phys = physics
        m, muscles = physics.model, physics.indices.muscles
        self.capacity = np.array(m.actuator_gainprm[muscles, 2])
        # per muscle, what mju_muscleGain needs besides length and velocity (read once, not per solve)
        self._curves = [(m.actuator_lengthrange[a].copy(), float(m.actuator_acc0[a]), m.actuator_gainprm[a, :9].copy(),
                         float(m.actuator_gainprm[a, 2])) for a in muscles]
        self._muscles = muscles
        left = np.array([n.startswith("left_") for n in physics.muscle_names])
        self._legs = (np.flatnonzero(left), np.flatnonzero(~left))
        self.effort_weight = float(effort_weight)
        #: Active-set rounds of the compiled solve before scipy's bvls takes over.
        self.max_rounds = 40
        self.reset()

    @property
    def muscle_curves(self) -> list[tuple[np.ndarray, float, np.ndarray, float]]:
        """Per muscle: MuJoCo's length range, acc0, the first 9 gain parameters and the peak force F0
        (what the force-length-velocity curve of a solve reads)."""
        return self._curves

    @property
    def legs(self) -> tuple[np.ndarray, np.ndarray]:
        """The muscle indices of the left and of the right leg (each leg is solved on its own)."""
        return self._legs

    def reset(self) -> None:
        """A new episode (the compiled solve's warm-start sets restart with the plant)."""

    def set_capacity(self, capacity: np.ndarray) -> None:
        """Force capacity per muscle (N), e.g. after fatigue or a strength change."""
        self.capacity = np.asarray(capacity, float).copy()

    def force_length_velocity(self) -> np.ndarray:
        """Each muscle's active force at full activation over F_max, at its present length and
        velocity (MuJoCo's muscle curve; 0 outside [lmin, lmax] of the optimal length)."""
        d = self._phys.data
        lengths = d.actuator_length[self._muscles].tolist()
        speeds = d.actuator_velocity[self._muscles].tolist()
        gain = mujoco.mju_muscleGain
        return np.array([-gain(ln, v, lr, acc0, prm) / f0
                         for ln, v, (lr, acc0, prm, f0) in zip(lengths, speeds, self._curves, strict=True)])

    def solve(self, tau: np.ndarray, arms: np.ndarray | None = None, flv: np.ndarray | None = None,
              lsq=None) -> np.ndarray:
        """Excitations (order ``physics.muscle_names``) for torques ``tau`` (order HUMAN_JOINT_ORDER).

        ``arms`` are the moment arms (n_muscles × human joints, m) and ``flv`` the force–length–velocity
        factors; by default the current ones. ``lsq(side, A, t, reg)`` solves one leg's bounded problem
        (default: scipy's bvls; the tests pass the compiled loop's active set)."""
        arms = self._phys.muscle_moment_arms() if arms is None else arms
        capacity = self.capacity * (self.force_length_velocity() if flv is None else flv)
        out = np.zeros(len(self.capacity))
        for side, legs in enumerate(self._legs):
            t = tau[3 * side: 3 * side + 3]
            if not t.any():
                continue
            A = arms[legs, 3 * side: 3 * side + 3].T * capacity[legs]
            scale = float(np.abs(A).max())
            if scale == 0.0:  # no muscle of this leg can pull right now
                continue
            reg = self.effort_weight * (scale * scale)
            out[legs] = bounded_least_squares(A, t, reg) if lsq is None else lsq(side, A, t, reg)
        return out
