"""Muscle redundancy: the excitations a user's nervous system picks for a desired joint torque.

Per leg, bounded regularized least squares

    min_u ‖R F u − τ‖² + λ s² ‖u‖²     subject to 0 ≤ u ≤ 1

with ``R`` the current moment arms (m), ``F`` each muscle's active force capacity *now* (N): F_max ×
strength × the force–length–velocity factor at the muscle's present length and velocity, from
MuJoCo's own muscle curve (``mju_muscleGain``), ``s`` the largest entry of ``R F`` (so λ is
scale-free) and ``u`` the excitations. The bounds are what make a weak user weak: a torque beyond
``R F`` at full excitation is simply not produced. Passive muscle forces are not compensated: the
solve sets the active torque the user adds to their body's passive dynamics.

The solver is a small active set on the bounds that only ever solves 3 × 3 systems (one per joint
of the leg); scipy's ``lsq_linear(method="bvls")`` solves the same problem (the tests compare them)
at ~20× the cost, which matters at 100 Hz. The problem is strictly convex (λ > 0): the point where
no muscle changes set is the unique optimum.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.optimize import lsq_linear


def _solve3(M: list[list[float]], r: list[float]) -> list[float]:
    """Solve a symmetric positive-definite 3 × 3 system by Cramer's rule."""
    (a, b, c), (_, e, f), (_, _, i) = M
    co0, co1, co2 = e * i - f * f, c * f - b * i, b * f - c * e
    det = a * co0 + b * co1 + c * co2
    x0 = (co0 * r[0] + co1 * r[1] + co2 * r[2]) / det
    x1 = (co1 * r[0] + (a * i - c * c) * r[1] + (b * c - a * f) * r[2]) / det
    x2 = (co2 * r[0] + (b * c - a * f) * r[1] + (a * e - b * b) * r[2]) / det
    return [x0, x1, x2]


def bounded_least_squares(A: np.ndarray, b: np.ndarray, reg: float, max_rounds: int = 40,
                          warm: list[int] | None = None) -> np.ndarray:
    """``argmin ‖A u − b‖² + reg·‖u‖²`` over ``0 ≤ u ≤ 1`` (``reg > 0``) for a 3 × n ``A``.

    Active set on the bounds: with the bounded muscles fixed at 0 or 1, the free ones solve
    ``u_F = A_Fᵀ (A_F A_Fᵀ + reg·I)⁻¹ r``, a 3 × 3 system (3 joints, not n = 9 muscles). Free
    muscles past a bound join the bound set; then the bound muscle whose gradient points furthest
    into the box leaves it, one at a time. If the rounds run out (not seen in the tests, which
    compare with scipy's bvls), scipy's ``lsq_linear`` solves the problem exactly.

    Written with Python floats on purpose: for 3 × 9 numbers every numpy call costs more than the
    arithmetic, and this runs 200 times per simulated second.

    ``warm`` is a list of per-muscle states (0 free, −1 at the lower bound, +1 at the upper) to start
    from, updated in place: at 100 Hz the active set rarely changes between solves, so one round is
    the usual cost. The start changes the path, never the optimum (the problem is strictly convex).
    """
    if A.shape[0] != 3:
        raise ValueError(f"bounded_least_squares needs 3 rows (joints), got {A.shape}")
    n = A.shape[1]
    cols = A.T.tolist()
    bb = [float(x) for x in b]
    state = [0] * n if warm is None else warm
    for _ in range(max_rounds):
        M = [[reg, 0.0, 0.0], [0.0, reg, 0.0], [0.0, 0.0, reg]]
        r = list(bb)
        for k in range(n):
            c0, c1, c2 = cols[k]
            if state[k] == 0:
                M[0][0] += c0 * c0
                M[0][1] += c0 * c1
                M[0][2] += c0 * c2
                M[1][1] += c1 * c1
                M[1][2] += c1 * c2
                M[2][2] += c2 * c2
            elif state[k] > 0:
                r[0] -= c0
                r[1] -= c1
                r[2] -= c2
        y = _solve3(M, r)
        u = [0.0] * n
        moved = False
        for k in range(n):
            if state[k] == 0:
                c0, c1, c2 = cols[k]
                uk = c0 * y[0] + c1 * y[1] + c2 * y[2]
                if uk < 0.0:
                    state[k], uk, moved = -1, 0.0, True
                elif uk > 1.0:
                    state[k], uk, moved = 1, 1.0, True
                u[k] = uk
            elif state[k] > 0:
                u[k] = 1.0
        if moved:
            continue
        res = list(-x for x in bb)  # A u − b
        for k in range(n):
            if u[k]:
                c0, c1, c2 = cols[k]
                res[0] += c0 * u[k]
                res[1] += c1 * u[k]
                res[2] += c2 * u[k]
        worst, worst_k = 0.0, -1
        for k in range(n):
            if state[k]:
                c0, c1, c2 = cols[k]
                g = c0 * res[0] + c1 * res[1] + c2 * res[2] + reg * u[k]
                if (state[k] < 0 < -g or state[k] > 0 < g) and abs(g) > worst:
                    worst, worst_k = abs(g), k
        if worst_k < 0:
            return np.array(u)
        state[worst_k] = 0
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
        #: Active-set rounds before scipy's bvls takes over (never reached in the tests' episodes).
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
        """Forget the warm-start active sets (a new episode starts from the same solver state)."""
        self._warm = tuple([0] * len(legs) for legs in self._legs)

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

    def solve(self, tau: np.ndarray, arms: np.ndarray | None = None, flv: np.ndarray | None = None) -> np.ndarray:
        """Excitations (order ``physics.muscle_names``) for torques ``tau`` (order HUMAN_JOINT_ORDER).

        ``arms`` are the moment arms (n_muscles × human joints, m) and ``flv`` the force–length–velocity
        factors; by default the current ones. Each leg's solve is warm-started from its previous
        active set."""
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
            out[legs] = bounded_least_squares(A, t, self.effort_weight * (scale * scale), self.max_rounds,
                                              warm=self._warm[side])
        return out
