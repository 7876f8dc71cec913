"""Muscle redundancy: the excitations a user's nervous system picks for a desired joint torque.

Per leg, bounded regularized least squares

    min_u ‖R F u − τ‖² + λ s² ‖u‖²     subject to 0 ≤ u ≤ 1

with ``R`` the current moment arms (m), ``F`` each muscle's active force capacity (F_max × strength,
N), ``s`` the largest entry of ``R F`` (so λ is scale-free) and ``u`` the excitations. The bounds are
what make a weak user weak: a torque beyond ``R F`` at full excitation is simply not produced.

The solver is scipy's ``nnls`` (lower bounds) inside a small active set for the upper bounds: solve
with only ``u ≥ 0``; clamp the muscles that want more than 1 at 1 and solve again for the rest; free a
clamped muscle whose gradient says it would rather drop below 1. The problem is strictly convex
(λ > 0), so the point where no muscle changes set is the unique optimum. ``lsq_linear(method="bvls")``
solves the same problem (the tests compare them) at ~25× the cost, which matters at 100 Hz.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls


def bounded_least_squares(A: np.ndarray, b: np.ndarray, reg: float, max_rounds: int = 20) -> np.ndarray:
    """``argmin ‖A u − b‖² + reg·‖u‖²`` over ``0 ≤ u ≤ 1`` (``reg > 0``)."""
    n = A.shape[1]
    at_top = np.zeros(n, bool)
    u = np.zeros(n)
    sqrt_reg = np.sqrt(reg)
    for _ in range(max_rounds):
        free = ~at_top
        rhs = b - A[:, at_top].sum(axis=1)
        k = int(free.sum())
        u = np.ones(n)
        if k:
            aug = np.vstack([A[:, free], sqrt_reg * np.eye(k)])
            u[free] = nnls(aug, np.concatenate([rhs, np.zeros(k)]))[0]
        over = free & (u > 1.0)
        # KKT at the upper bound: the gradient of the objective must push u up (≤ 0)
        grad = A.T @ (A @ u - b) + reg * u
        release = at_top & (grad > 0.0)
        if not over.any() and not release.any():
            return u
        at_top = (at_top & ~release) | over
    return np.clip(u, 0.0, 1.0)


class MuscleRedundancySolver:
    """Excitations for desired joint torques, one bounded least-squares problem per leg."""

    def __init__(self, physics, effort_weight: float) -> None:
        self._phys = physics
        self.capacity = np.array(physics.model.actuator_gainprm[physics.indices.muscles, 2])
        left = np.array([n.startswith("left_") for n in physics.muscle_names])
        self._legs = (np.flatnonzero(left), np.flatnonzero(~left))
        self.effort_weight = float(effort_weight)

    def set_capacity(self, capacity: np.ndarray) -> None:
        """Force capacity per muscle (N), e.g. after fatigue or a strength change."""
        self.capacity = np.asarray(capacity, float).copy()

    def solve(self, tau: np.ndarray, arms: np.ndarray | None = None) -> np.ndarray:
        """Excitations (order ``physics.muscle_names``) for torques ``tau`` (order HUMAN_JOINT_ORDER).

        ``arms`` are the moment arms (n_muscles × human joints, m); by default the current ones."""
        arms = self._phys.muscle_moment_arms() if arms is None else arms
        u = np.zeros(len(self.capacity))
        for side, legs in enumerate(self._legs):
            t = tau[3 * side: 3 * side + 3]
            if not np.any(t):
                continue
            A = arms[legs, 3 * side: 3 * side + 3].T * self.capacity[legs]
            scale = float(np.max(np.abs(A)))
            u[legs] = bounded_least_squares(A, t, self.effort_weight * scale**2)
        return u
