"""The estimator's block (csrc/estimator.c) restated in numpy, on an
:class:`~exo_hri_bench.estimation.inverse_dynamics.InverseDynamicsEstimator`'s own state.

Per sample: each channel's Kalman differentiator (x ← T·x + g·z; a first sample sets positions to the
measurements and rates to 0), the (q, q̇, q̈) row the dynamics needs (the IMU's root accelerations
as measured, floating base), the motor side damping·q̇ − τ_motor; then per block Pinocchio's RNEA of
every row (one ``rnea`` call per sample here, the batched one in the shipped path: the same numbers),
τ̂_HRI = RNEA[joints] + damping·q̇ − τ_motor, and the trapezoidal energy of τ̂·q̇ carried from the
last block. The same operations in the same order as C, so they agree to the bit.
"""

from __future__ import annotations

import numpy as np

from exo_hri_bench.icpg.energy import continue_energy


def _advance(est, z: np.ndarray, first: bool, row: np.ndarray) -> None:
    x, nv, zc = est._x, est._nv, z[est._meas]
    if first:
        x[0], x[1], x[2] = zc, 0.0, 0.0
    else:
        t00, t01, t02, t10, t11, t12, t20, t21, t22, g0, g1, g2 = est._rows
        x0, x1, x2 = x[0].copy(), x[1].copy(), x[2].copy()
        x[0] = t00 * x0 + t01 * x1 + t02 * x2 + g0 * zc
        x[1] = t10 * x0 + t11 * x1 + t12 * x2 + g1 * zc
        x[2] = t20 * x0 + t21 * x1 + t22 * x2 + g2 * zc
    row[:3 * nv] = 0.0
    for i in range(3):
        row[i * nv + est._dof] = x[i]
    if est.n_values == 12:
        row[2 * nv:2 * nv + 2] = z[10:12]
    row[3 * nv:3 * nv + 4] = est._damping * x[1, :4] - z[4:8]
    row[3 * nv + 4:] = x[1, :4]


def update_block(est, t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """τ̂_HRI, q̇ and the energy per joint after each sample, (n, 4) each; ``est``'s state advanced."""
    t, values = np.asarray(t, float), np.asarray(values, float)
    n, first = len(t), est._t is None
    gaps = est._checked_gaps(t, values, first)  # names a faulty sample before any state changes
    nv, pin = est._nv, est._pin
    out = np.empty((n, est._width))
    for k in range(n):
        _advance(est, values[k], first and k == 0, out[k])
    rnea = np.array([pin.rnea(est._model, est._data, q, v, a) for q, v, a in
                     zip(out[:, :nv], out[:, nv:2 * nv], out[:, 2 * nv:3 * nv], strict=True)])
    tau = rnea[:, est._jd] + out[:, 3 * nv:3 * nv + 4]
    vel = out[:, 3 * nv + 4:]
    power = tau * vel
    if first:  # a first sample integrates nothing: the energy starts after it
        energy = np.empty_like(power)
        energy[0] = est._energy
        energy[1:] = continue_energy(power[1:], power[0], est._energy, gaps[1:])
    else:
        energy = continue_energy(power, est._last_power, est._energy, gaps)
    est._t = float(t[-1])
    est._last_power[:], est._energy[:] = power[-1], energy[-1]
    est._last_row = out[-1]
    return tau, vel, energy
