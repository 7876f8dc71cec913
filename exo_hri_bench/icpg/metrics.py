"""Episode metrics shared by every task: one definition, used by the envs, the CLI and leaderboards.

All functions take plain arrays sampled at a fixed rate, so they are testable without a simulator.
A *schedule* is the hidden desired gait frequency as segments: segment ``k`` starts at
``k · segment_s`` and asks for ``omega_d[k]`` (rad/s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: IAE at which the score's tracking half is worth 1/e of its 50 points (rad).
IAE_SCALE_RAD = 0.5

#: Steady-state windows of the paper's strong-muscle result (s), Sec. IV-A.
PAPER_STEADY_WINDOWS_S: tuple[tuple[float, float], ...] = ((7.0, 10.0), (18.0, 20.0), (27.0, 30.0))


def in_band(omega: np.ndarray, omega_d: np.ndarray, band: float) -> np.ndarray:
    return np.abs(np.asarray(omega) - np.asarray(omega_d)) <= band


def time_to_band(
    t: np.ndarray,
    omega: np.ndarray,
    omega_d: np.ndarray,
    band: float,
    segment_starts: Sequence[float],
    hold_s: float = 1.0,
) -> list[float | None]:
    """Per segment: seconds from its start until ω first enters the band and stays ``hold_s``.

    ``None`` when that never happens before the segment ends (a dwell cut short by the segment's
    end does not count).
    """
    t, inside = np.asarray(t, float), in_band(omega, omega_d, band)
    bounds = list(segment_starts) + [np.inf]
    out: list[float | None] = []
    eps = 1e-9
    for start, end in zip(bounds[:-1], bounds[1:], strict=True):
        idx = np.flatnonzero((t >= start - eps) & (t < end - eps))
        result = None
        entry = None
        for k in idx:
            if inside[k]:
                if entry is None:
                    entry = t[k]
                if t[k] - entry >= hold_s - eps:
                    result = float(entry - start)
                    break
            else:
                entry = None
        out.append(result)
    return out


def integral_abs_error(
    t: np.ndarray,
    omega: np.ndarray,
    omega_d: np.ndarray,
    windows: Sequence[tuple[float, float]] = PAPER_STEADY_WINDOWS_S,
    dead_zone: float = 0.0,
) -> float:
    """∫ max(|ω − ω_d| − ``dead_zone``, 0) dt over the windows (rad), trapezoidal on the samples
    inside each window; ``dead_zone`` 0 is the IAE itself."""
    t = np.asarray(t, float)
    err = np.maximum(np.abs(np.asarray(omega, float) - np.asarray(omega_d, float)) - dead_zone, 0.0)
    total = 0.0
    for lo, hi in windows:
        m = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        if m.sum() >= 2:
            total += float(np.trapezoid(err[m], t[m]))
    return total


def amplification(energy: np.ndarray, e_eff: np.ndarray, min_abs_energy: float = 1e-6) -> float | None:
    """Mean of E_eff / E over samples where |E| > ``min_abs_energy``; None if there are none."""
    e, g = np.asarray(energy, float), np.asarray(e_eff, float)
    m = np.abs(e) > min_abs_energy
    return float(np.mean(g[m] / e[m])) if m.any() else None


def interaction_jumps(pushing: np.ndarray) -> int:
    """Number of distinct interaction pulses (rising edges of a boolean 'user applying' signal)."""
    p = np.asarray(pushing, bool)
    return int(p[0]) + int(np.sum(p[1:] & ~p[:-1])) if p.size else 0


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x**2))) if x.size else 0.0


def safety_violations(omega: np.ndarray, rho: np.ndarray, omega_range, rho_range) -> int:
    """Samples with ω or ρ outside their safe ranges."""
    w, r = np.asarray(omega), np.asarray(rho)
    bad = (w < omega_range[0]) | (w > omega_range[1]) | (r < rho_range[0]) | (r > rho_range[1])
    return int(bad.sum())


def user_effort(t: np.ndarray, activation: np.ndarray) -> float:
    """∫ Σ_muscles a² dt: the user's muscular effort (s), activations sampled at times ``t``."""
    a = np.asarray(activation, float)
    return float(np.trapezoid(np.sum(a.reshape(len(t), -1) ** 2, axis=1), np.asarray(t, float)))


def absolute_work(t: np.ndarray, power: np.ndarray) -> float:
    """∫ Σ_joints |P| dt (J): every joule the user puts in or takes out, so pushes and resistance both count."""
    p = np.abs(np.asarray(power, float)).reshape(len(t), -1).sum(axis=1)
    return float(np.trapezoid(p, np.asarray(t, float)))


def peak_abs(x: np.ndarray) -> float:
    """Largest magnitude over samples and channels (e.g. peak interaction torque, N·m)."""
    x = np.asarray(x, float)
    return float(np.max(np.abs(x))) if x.size else 0.0


def tracking_error_deg(reference: np.ndarray, actual: np.ndarray) -> dict[str, float]:
    """Exo joint tracking error, max and RMS over samples and joints, in degrees (inputs in rad)."""
    err = np.degrees(np.asarray(actual, float) - np.asarray(reference, float))
    return {"max_deg": peak_abs(err), "rms_deg": rms(err)}


def success(times_to_band: list[float | None]) -> bool:
    """An episode succeeds when ω reached and held the band in every segment."""
    return bool(times_to_band) and all(v is not None for v in times_to_band)


def steady_windows(segment_s: float, n_segments: int) -> tuple[tuple[float, float], ...]:
    """Steady-state windows of a schedule: the paper's for its 3 × 10 s schedule, otherwise the last
    30 % of every segment (the share of the paper's windows in its segments, 7 of 30 s)."""
    if n_segments == 3 and abs(segment_s - 10.0) < 1e-9:
        return PAPER_STEADY_WINDOWS_S
    return tuple(((k + 0.7) * segment_s, (k + 1.0) * segment_s) for k in range(n_segments))


def frequency_metrics(t: np.ndarray, omega: np.ndarray, schedule: Sequence[float], segment_s: float,
                      band: float, omega0: float | None = None) -> dict:
    """Time to band per segment, success, steady-state IAE, the part of it outside the band (the error
    beyond ``band``, which a user who relaxes inside the band signals; the rest no observation
    carries), and per segment the overshoot (how far
    ω went past the band on the far side of the change, rad/s) and band exits after first entry
    (oscillation), of a gait-frequency record.

    ``t`` are the sample times (s from the episode start) and ``omega`` the gait frequency there;
    ``omega0``, when given, is ω at t = 0 and joins the record, so a start inside the band counts.
    ω_d comes from the schedule itself: a sample exactly at a change belongs to the new segment for
    the time to band and closes the old segment's window for the IAE.
    """
    t, w = np.asarray(t, float), np.asarray(omega, float)
    if omega0 is not None:
        t, w = np.concatenate([[0.0], t]), np.concatenate([[omega0], w])
    sched, last = np.asarray(schedule, float), len(schedule) - 1
    wd_new = sched[np.clip(np.floor(t / segment_s + 1e-9).astype(int), 0, last)]
    wd_old = sched[np.clip(np.ceil(t / segment_s - 1e-9).astype(int) - 1, 0, last)]
    starts = [k * segment_s for k in range(len(schedule))]
    ttb = time_to_band(t, w, wd_new, band, starts)
    seg = np.clip(np.floor(t / segment_s + 1e-9).astype(int), 0, last)
    over, exits = [], []
    for k in range(len(schedule)):
        m = seg == k
        if not m.any():
            over.append(0.0)
            exits.append(0)
            continue
        before = float(w[m][0])  # where the segment starts from
        up = sched[k] >= before
        excess = (w[m] - (sched[k] + band)) if up else ((sched[k] - band) - w[m])
        over.append(float(max(0.0, excess.max())))
        inside = in_band(w[m], sched[k], band)
        first = int(np.argmax(inside)) if inside.any() else len(inside)
        after = inside[first:]
        exits.append(int(np.sum(after[:-1] & ~after[1:])))
    windows = steady_windows(segment_s, len(schedule))
    return {"time_to_band_s": ttb, "success": success(ttb),
            "steady_iae": integral_abs_error(t, w, wd_old, windows),
            "steady_iae_outside_band": integral_abs_error(t, w, wd_old, windows, dead_zone=band),
            "overshoot_rad_s": over, "band_exits": exits}


def episode_score(time_to_band: Sequence[float | None], steady_iae: float) -> float:
    """The leaderboard's per-episode score, 0–100: ``100·(0.5·reached + 0.5·exp(−IAE / 0.5 rad))``
    with ``reached`` the fraction of segments whose band was reached and held."""
    reached = float(np.mean([v is not None for v in time_to_band])) if len(time_to_band) else 0.0
    return 100.0 * (0.5 * reached + 0.5 * math.exp(-steady_iae / IAE_SCALE_RAD))


def score_of(episode_metrics: dict[str, Any]) -> float:
    """:func:`episode_score` of an env's ``info["episode_metrics"]``."""
    return episode_score(episode_metrics["time_to_band_s"], episode_metrics["steady_iae"])
