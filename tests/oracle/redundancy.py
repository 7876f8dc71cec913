"""The muscle-redundancy solve as csrc/plant.c runs it: an active set on the bounds over 3 × 3
systems, warm-started per leg from the last solve's set, in Python floats in C's order (so the
compiled plant and the oracle plant agree to the bit)."""

from __future__ import annotations

import numpy as np

from exo_hri_bench.user.redundancy import bounded_least_squares as scipy_bvls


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
    into the box leaves it, one at a time. If the rounds run out, scipy's bvls (the shipped
    :func:`~exo_hri_bench.user.redundancy.bounded_least_squares`) solves the problem, as C then does.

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
    return scipy_bvls(A, b, reg)


class ActiveSetSolve:
    """:meth:`MuscleRedundancySolver.solve` with the compiled loop's active set and its warm starts."""

    def __init__(self, solver) -> None:
        self.solver = solver
        self.warm = tuple([0] * len(legs) for legs in solver.legs)

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        sv = self.solver
        return sv.solve(tau, lsq=lambda side, A, t, reg: bounded_least_squares(A, t, reg, sv.max_rounds,
                                                                               warm=self.warm[side]))
