"""Episode metrics shared by every task: one definition, used by the envs, the CLI and leaderboards.

All functions take plain arrays sampled at a fixed rate, so they are testable without a simulator.
A *schedule* is the hidden desired gait frequency as segments: segment ``k`` asks for ``omega_d[k]``
(rad/s) and lasts ``segment_s`` (one length for every segment) or ``segment_s[k]`` (a length per
segment, as the ranking tasks draw them).

The benchmark's score is :func:`wearer_score` over :func:`wearer_metrics`: what the wearer
experiences, per segment, after a settling allowance (docs/scoring.md).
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


#: The wearer's settling allowance at the start of every segment (s): time in band and the error
#: outside it are measured after it. It covers the iCPG's own transient (the oracle, which sets the
#: right E_eff from the first step, settles within about 1 s) and the two pulses a wearer needs to
#: signal a change (docs/scoring.md).
SETTLE_S = 2.0
#: The headline's weights on the parts (:func:`wearer_score`).
SCORE_WEIGHTS = {"time_in_band": 0.5, "settled": 0.5}
#: Bumped whenever the score's definition changes; a leaderboard records it with every cell.
SCORE_VERSION = 2


def segment_bounds(n_segments: int, segment_s) -> tuple[np.ndarray, np.ndarray]:
    """Start and end times (s) of a schedule's segments: ``segment_s`` one length or one per segment."""
    lengths = np.broadcast_to(np.asarray(segment_s, float), (n_segments,)) if np.ndim(segment_s) == 0 \
        else np.asarray(segment_s, float)
    if lengths.shape != (n_segments,):
        raise ValueError(f"segment_s must be one length or {n_segments} of them (got {len(lengths)})")
    ends = np.cumsum(lengths)
    return ends - lengths, ends


def segment_index(t, starts: np.ndarray) -> np.ndarray:
    """The segment a time belongs to (a time exactly at a change belongs to the new segment)."""
    return np.clip(np.searchsorted(starts, np.asarray(t, float) + 1e-9, side="right") - 1, 0, len(starts) - 1)


def wearer_metrics(t: np.ndarray, omega: np.ndarray, schedule: Sequence[float], segment_s, band: float,
                   activation_sq: np.ndarray | None = None, power: np.ndarray | None = None,
                   settle_s: float = SETTLE_S) -> dict[str, Any]:
    """Per segment, what the wearer experiences (docs/scoring.md):

    * ``time_in_band``: the fraction of the segment after ``settle_s`` with |ω − ω_d| ≤ ``band``;
    * ``error_outside_band_rad_s``: the mean over that window of max(|ω − ω_d| − band, 0) — a mean,
      so a longer window does not grow it;
    * ``time_to_settle_s``: from the segment's start until ω entered the band for the last time and
      stayed in it to the segment's end (None when it ends outside); ``settled`` is the share of the
      segment spent so settled, 0 for None;
    * ``effort_activation`` (mean Σ a² per second) and ``effort_work_w`` (mean Σ|P| of the user's
      joints, W) over the segment, when the record has them.

    ``t`` are the sample times (the time after each sample period, from the episode start), ``omega``
    the gait frequency there. Also the headline ``score`` (:func:`wearer_score`).
    """
    t, w = np.asarray(t, float), np.asarray(omega, float)
    starts, ends = segment_bounds(len(schedule), segment_s)
    seg = segment_index(t - 1e-9, starts)  # a sample is the period ending at t: it belongs where it began
    inside = in_band(w, np.asarray(schedule, float)[seg], band)
    err = np.maximum(np.abs(w - np.asarray(schedule, float)[seg]) - band, 0.0)
    out: dict[str, list] = {k: [] for k in ("time_in_band", "error_outside_band_rad_s", "time_to_settle_s",
                                            "settled", "effort_activation", "effort_work_w")}
    eps = 1e-9
    for k, (lo, hi) in enumerate(zip(starts, ends, strict=True)):
        m = (seg == k) & (t <= hi + eps)
        win = m & (t > lo + settle_s + eps)
        out["time_in_band"].append(float(inside[win].mean()) if win.any() else 0.0)
        out["error_outside_band_rad_s"].append(float(err[win].mean()) if win.any() else None)
        idx = np.flatnonzero(m)
        if idx.size == 0 or not inside[idx[-1]]:
            stay = None
        else:
            outside = idx[~inside[idx]]
            stay = float(t[outside[-1]] - lo) if outside.size else 0.0
        out["time_to_settle_s"].append(stay)
        out["settled"].append(0.0 if stay is None else float(1.0 - stay / (hi - lo)))
        for name, x, fn in (("effort_activation", activation_sq, lambda a: np.sum(a, axis=1)),
                            ("effort_work_w", power, lambda p: np.sum(np.abs(p), axis=1))):
            if x is None or idx.size == 0:
                out[name].append(None)
            else:
                out[name].append(float(np.mean(fn(np.asarray(x, float).reshape(len(t), -1)[idx]))))
    res: dict[str, Any] = dict(out)
    res["band_rad_s"], res["settle_s"] = float(band), float(settle_s)
    res["score"] = wearer_score(res)
    return res


def wearer_score(parts: dict[str, Any]) -> float:
    """The leaderboard's per-episode score, 0–100: the mean over segments of
    ``100·(0.5·time_in_band + 0.5·settled)`` (:func:`wearer_metrics`). Both parts count time in the
    band, never a touch: a gait that sweeps through the band, or sits near it, collects little."""
    tib, settled = parts["time_in_band"], parts["settled"]
    if not tib:
        return 0.0
    w = SCORE_WEIGHTS
    return float(100.0 * np.mean([w["time_in_band"] * a + w["settled"] * b for a, b in zip(tib, settled, strict=True)]))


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
        ins, ts = inside[idx], t[idx]
        # each in-band run's entry: the time of its first sample, carried along the run
        begins = ins & ~np.concatenate(([False], ins[:-1]))
        entry = ts[np.maximum.accumulate(np.where(begins, np.arange(len(ins)), 0))] if len(ins) else ts
        held = np.flatnonzero(ins & (ts - entry >= hold_s - eps))
        out.append(float(entry[held[0]] - start) if len(held) else None)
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


def steady_windows(segment_s, n_segments: int) -> tuple[tuple[float, float], ...]:
    """Steady-state windows of a schedule: the paper's for its 3 × 10 s schedule, otherwise the last
    30 % of every segment (the share of the paper's windows in its segments, 7 of 30 s)."""
    if n_segments == 3 and np.ndim(segment_s) == 0 and abs(segment_s - 10.0) < 1e-9:
        return PAPER_STEADY_WINDOWS_S
    starts, ends = segment_bounds(n_segments, segment_s)
    return tuple((float(a + 0.7 * (b - a)), float(b)) for a, b in zip(starts, ends, strict=True))


def frequency_metrics(t: np.ndarray, omega: np.ndarray, schedule: Sequence[float], segment_s,
                      band: float, omega0: float | None = None) -> dict:
    """Time to band per segment, success, steady-state IAE, the part of it outside the band (the error
    beyond ``band``, which a user who relaxes inside the band signals; the rest no observation
    carries), and per segment the overshoot (how far
    ω went past the band on the far side of the change, rad/s) and band exits after first entry
    (oscillation), of a gait-frequency record: the paper's metrics (the score is :func:`wearer_metrics`'s).

    ``t`` are the sample times (s from the episode start) and ``omega`` the gait frequency there;
    ``omega0``, when given, is ω at t = 0 and joins the record, so a start inside the band counts.
    ω_d comes from the schedule itself: a sample exactly at a change belongs to the new segment for
    the time to band and closes the old segment's window for the IAE.
    """
    t, w = np.asarray(t, float), np.asarray(omega, float)
    if omega0 is not None:
        t, w = np.concatenate([[0.0], t]), np.concatenate([[omega0], w])
    sched = np.asarray(schedule, float)
    starts, _ = segment_bounds(len(schedule), segment_s)
    seg = segment_index(t, starts)
    wd_new = sched[seg]
    wd_old = sched[segment_index(t - 2e-9, starts)]
    ttb = time_to_band(t, w, wd_new, band, list(starts))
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


def paper_score(time_to_band: Sequence[float | None], steady_iae: float) -> float:
    """Score version 1 (package ≤ 0.16), kept for the paper's reproduction tables only:
    ``100·(0.5·reached + 0.5·exp(−IAE / 0.5 rad))`` with ``reached`` the fraction of segments whose
    band was touched and held 1 s. A policy that reads nothing collects its first half by sweeping
    through the band; the leaderboard scores with :func:`wearer_score`."""
    reached = float(np.mean([v is not None for v in time_to_band])) if len(time_to_band) else 0.0
    return 100.0 * (0.5 * reached + 0.5 * math.exp(-steady_iae / IAE_SCALE_RAD))


def score_of(episode_metrics: dict[str, Any]) -> float:
    """The leaderboard's score (:func:`wearer_score`) of an env's ``info["episode_metrics"]``."""
    return float(episode_metrics["wearer"]["score"])
