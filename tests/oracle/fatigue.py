"""The 3CC-r fatigue step (:mod:`exo_hri_bench.user.fatigue`'s equations), which csrc/plant.c
integrates in place on a :class:`MuscleFatigue`'s arrays: explicit Euler, clipped to [0, 1] and
renormalized so the three fractions sum to 1."""

from __future__ import annotations

import numpy as np


def step(f, target: np.ndarray, dt: float) -> np.ndarray:
    """Advance ``f`` (a MuscleFatigue) ``dt`` seconds under target loads; the active fraction M_A."""
    c = f.config
    if max(c.develop_gain, c.relax_gain) * dt >= 1.0:
        raise ValueError(f"fatigue step: dt = {dt} s is too long for gains of {c.develop_gain} /s")
    tl = np.clip(target, 0.0, 1.0)
    ma, mr, mf = f.active, f.resting, f.fatigued
    need = tl - ma
    ctrl = np.where(need > 0, c.develop_gain * np.minimum(need, mr), c.relax_gain * need)
    rr = np.where(tl <= 0.0, c.rest_recovery_factor * c.recovery_rate, c.recovery_rate)
    ma = ma + dt * (ctrl - c.fatigue_rate * ma)
    mr = mr + dt * (-ctrl + rr * mf)
    mf = mf + dt * (c.fatigue_rate * f.active - rr * mf)
    ma, mr, mf = np.clip(ma, 0, 1), np.clip(mr, 0, 1), np.clip(mf, 0, 1)
    total = ma + mr + mf
    # in place, as C integrates them (the arrays' addresses are what the compiled plant holds)
    f.active[:], f.resting[:], f.fatigued[:] = ma / total, mr / total, mf / total
    return f.active.copy()
