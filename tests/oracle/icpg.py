"""The iCPG's rollout (csrc/icpg.c) restated from eq. (2)'s per-term functions of
:mod:`exo_hri_bench.icpg.cpg`, one semi-implicit Euler step at a time.

Semi-implicit Euler: the accelerations at the old state update the rates, the new rates the
positions; a position pushed past its guard (ω_max or ρ_max less the guard margin, or below 0) is
projected back with its outward rate removed. The phases follow φ̇ = ω + Σ η sin(φ_i − φ_j − φ_ij)
at the new ω. C may order its sums differently (the coupling pair by pair, eq. (4) by the harmonics
recurrence): compared at :data:`TOLERANCE`.
"""

from __future__ import annotations

import numpy as np

from exo_hri_bench.icpg.cpg import ICPG, amplitude_acceleration, frequency_acceleration, harmonics, phase_velocity

#: Absolute tolerance of a block of up to ~50 steps against C (rad/s, deg, rad): the rounding of a
#: few hundred operations, far below any physical effect (measured over the test's 300 blocks: 0, the
#: two agree to the bit today; the tolerance leaves C free to reorder its sums).
TOLERANCE = 1e-9


def _guard(x: float, x_dot: float, upper: float) -> tuple[float, float]:
    if x > upper:
        return upper, min(x_dot, 0.0)
    if x < 0.0:
        return 0.0, max(x_dot, 0.0)
    return x, x_dot


def rollout(cpg: ICPG, e_eff: float, n: int) -> dict[str, np.ndarray]:
    """``n`` steps of ``cpg`` with E_eff = ``e_eff`` from its present state (the state is advanced)."""
    p, s, dt = cpg.params, cpg.state, cpg.params.dt
    out = {"omega": np.empty(n), "omega_ddot": np.empty(n), "rho": np.empty(n), "phase": np.empty((n, 4))}
    for k in range(n):
        w_dd = frequency_acceleration(s.omega, s.omega_dot, e_eff, p)
        r_dd = amplitude_acceleration(s.rho, s.rho_dot, e_eff, p)
        s.omega_dot += dt * w_dd
        s.rho_dot += dt * r_dd
        s.omega += dt * s.omega_dot
        s.rho += dt * s.rho_dot
        s.omega, s.omega_dot = _guard(s.omega, s.omega_dot, p.omega_max - p.guard_margin)
        s.rho, s.rho_dot = _guard(s.rho, s.rho_dot, p.rho_max - p.guard_margin)
        s.phase = s.phase + dt * phase_velocity(s.phase, s.omega, p)
        s.omega_ddot = w_dd
        out["omega"][k], out["omega_ddot"][k], out["rho"][k], out["phase"][k] = s.omega, w_dd, s.rho, s.phase
    out["references"] = joint_references(cpg, out["phase"], out["rho"]) if n else np.empty((0, 4))
    return out


def joint_references(cpg: ICPG, phase: np.ndarray, rho) -> np.ndarray:
    """Eq. (4) in numpy: ξ + ρ · Σ_h (a_h cos hφ + b_h sin hφ), the harmonics by the angle-addition
    recurrence (``harmonics``) — what csrc/icpg.c computes, in the same order."""
    phi, r = np.asarray(phase, float), np.asarray(rho, float)
    cos_h, sin_h = harmonics(phi, cpg._a.shape[1])
    series = np.sum(cpg._a * cos_h + cpg._b * sin_h, axis=-1)
    return cpg._xi + (r[..., None] if np.ndim(r) else r) * series
