"""Where a muscle path's via site (its "pulley") sits at each joint it crosses.

A path crosses a joint on one straight segment, from a pulley site on one of the joint's two segments
to a far site on the other. Its moment arm is then |∂L/∂q| = a·r·sin ψ / L (r and a: the two sites'
distances from the joint centre, ψ the angle between them at the centre), so it peaks inside the
joint range and falls towards both ends, without the cylinder wrapping that would hold it constant
(and that cost a sixth of every physics step, docs/performance.md).

The pulley is placed by solving two conditions (two unknowns: its distance and its angle):

* the moment arm at the middle of the joint's range equals the published value (Geyer & Herr 2010,
  scaled to the user's stature);
* the moment arms at the two ends of the range are equal, so the arm falls symmetrically.

The geometry is planar (every site lies in the leg's sagittal plane): x forward, z up, hinge about y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


def _rotate(v: np.ndarray, phi: float) -> np.ndarray:
    """Rotate the sagittal vector ``v = (x, z)`` about +y by ``phi`` (MuJoCo's right-hand rule)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])


def moment_arm(far: np.ndarray, pulley: np.ndarray, q: float, turn: float) -> float:
    """∂L/∂q of the segment from ``pulley`` to ``far`` (both relative to the joint centre, in their
    own segment's frame at q = 0), with ``far`` turned by ``turn · q`` relative to the pulley's frame."""
    g = _rotate(far, turn * q)
    dg = turn * np.array([g[1], -g[0]])  # d/dphi of a +y rotation: (x, z) -> (z, -x)
    v = g - pulley
    return float(dg @ v / np.linalg.norm(v))


@dataclass(frozen=True)
class Pulley:
    """A solved pulley site: position (x, z) relative to the joint centre in its segment's frame."""

    position: tuple[float, float]
    #: −∂L/∂q over the joint range at (lower end, middle, upper end): positive flexes the joint.
    arms: tuple[float, float, float]


def place_pulley(far: np.ndarray, turn: float, joint_range: tuple[float, float], published_arm: float,
                 flexes: bool) -> Pulley:
    """Solve the pulley site for one joint crossing.

    ``far``: the far site relative to the joint centre in its segment's frame; ``turn``: ±1, how the far
    segment turns relative to the pulley's segment per unit of the joint coordinate; ``flexes``: whether
    the muscle flexes (dorsiflexes) the joint, i.e. −∂L/∂q > 0 over the range.
    """
    far = np.asarray(far, dtype=float)
    lo, hi = joint_range
    mid = 0.5 * (lo + hi)
    sign = 1.0 if flexes else -1.0
    g = _rotate(far, turn * mid)
    normal = np.array([-g[1], g[0]]) / np.linalg.norm(g)

    def residual(x):
        p = x[0] * np.array([np.cos(x[1]), np.sin(x[1])])
        return [-sign * moment_arm(far, p, mid, turn) / published_arm - 1.0,
                (moment_arm(far, p, lo, turn) - moment_arm(far, p, hi, turn)) / published_arm]

    # Start perpendicular to the far site's direction, on the side that gives the wanted sign.
    for start in (normal, -normal):
        p0 = published_arm * start
        if -sign * moment_arm(far, p0, mid, turn) <= 0.0:
            continue
        sol = least_squares(residual, [published_arm, np.arctan2(p0[1], p0[0])], xtol=1e-15, ftol=1e-15, gtol=1e-15)
        p = sol.x[0] * np.array([np.cos(sol.x[1]), np.sin(sol.x[1])])
        arms = tuple(-moment_arm(far, p, q, turn) for q in (lo, mid, hi))
        if sol.x[0] > 0.0 and np.max(np.abs(sol.fun)) < 1e-9 and all(sign * a > 0.0 for a in arms):
            return Pulley(position=(float(p[0]), float(p[1])), arms=arms)
    raise ValueError(f"no pulley site gives a moment arm of {published_arm:.4f} m with one sign over the range "
                     f"{np.degrees(lo):.0f}..{np.degrees(hi):.0f} deg for a far site at {far.round(4).tolist()}")
