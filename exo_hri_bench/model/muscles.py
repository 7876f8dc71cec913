"""The nine muscles per leg (Geyer & Herr 2010 / Song & Geyer 2015 set) and their paths.

Values: the reflex-model muscle set of Geyer & Herr (2010) and Song & Geyer (2015) (F_max N, moment
arms m). Each muscle is a MuJoCo muscle on a spatial
tendon through sites: at every joint it crosses, a pulley site (pulleys.py) on one side of the joint
and a far site on the other, placed so the moment arm equals the published value (mid-range where
the source gives a range) at the middle of the joint range, with the sign set by the side
(anterior/posterior) the path passes, and falls to the same fraction of it at both ends of the range
(≈ 0.5 at the hip and knee, ≈ 0.8 at the ankle for this geometry). Geyer & Herr hold the arms
constant; real ones vary with the angle much like this, and the paths need no wrapping cylinders.
Moment arms scale with stature (H / 1.8 m; the Geyer–Herr model's size). One exception to the
mid-range rule: TA takes the top of its range (0.04 m of 0.01–0.04), since at mid-range (0.025 m) its
800 N give 16 N·m of dorsiflexion, below the published healthy range (tests/test_model.py); GAS and SOL
take their mid-range 0.04 m (0.05 m gave 256 N·m of plantarflexion, above that range).

Group used for per-group strength (a biarticular muscle belongs to one group, its main action in
gait): HAM and BFSH are knee flexors, RF and VAS knee extensors, GAS and SOL plantarflexors.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Stature the Geyer–Herr moment arms refer to (m). Assumption.
REFERENCE_STATURE_M = 1.8


@dataclass(frozen=True)
class Crossing:
    """A joint the muscle crosses: joint name, moment arm (m), side the path passes (+1 anterior)."""

    joint: str
    moment_arm: float
    side: int


@dataclass(frozen=True)
class MuscleSpec:
    name: str
    group: str
    f_max: float
    origin: tuple[str, float, float]  # (segment, x fraction-or-m, z as fraction of segment length)
    insertion: tuple[str, float, float]
    crossings: tuple[Crossing, ...]
    description: str


_ANT, _POST = 1, -1
# Paths: (segment, x, z). Thigh and shank: x in m (forward), z as a fraction of the segment length
# (negative is distal). Pelvis: x, z in m from the hip centre. Foot: x as a fraction of foot length
# from the ankle (negative is behind it), z as a fraction of the ankle height (negative is below it).
# A biarticular path passes a via site mid-segment, the far site of both its crossings. At each
# crossing, the pulley goes on the segment whose neighbouring path point (origin, via or insertion)
# is nearer the joint; the farther point is the far site (human.py).
MUSCLES: tuple[MuscleSpec, ...] = (
    MuscleSpec("HFL", "hip_flexors", 2000.0, ("pelvis", 0.03, 0.10), ("thigh", 0.01, -0.25),
               (Crossing("hip", 0.08, _ANT),), "hip flexors (iliopsoas)"),
    MuscleSpec("GLU", "hip_extensors", 1500.0, ("pelvis", -0.05, 0.10), ("thigh", -0.01, -0.25),
               (Crossing("hip", 0.08, _POST),), "hip extensors (gluteus maximus)"),
    MuscleSpec("HAM", "knee_flexors", 3000.0, ("pelvis", -0.06, -0.07), ("shank", -0.01, -0.18),
               (Crossing("hip", 0.08, _POST), Crossing("knee", 0.05, _POST)), "hamstrings (biarticular)"),
    MuscleSpec("RF", "knee_extensors", 1200.0, ("pelvis", 0.04, 0.09), ("shank", 0.06, -0.18),
               (Crossing("hip", 0.08, _ANT), Crossing("knee", 0.05, _ANT)), "rectus femoris (biarticular)"),
    MuscleSpec("VAS", "knee_extensors", 6000.0, ("thigh", 0.03, -0.5), ("shank", 0.06, -0.18),
               (Crossing("knee", 0.05, _ANT),), "vasti"),
    MuscleSpec("BFSH", "knee_flexors", 350.0, ("thigh", -0.01, -0.5), ("shank", -0.01, -0.18),
               (Crossing("knee", 0.04, _POST),), "biceps femoris short head"),
    MuscleSpec("GAS", "ankle_plantarflexors", 1500.0, ("thigh", -0.01, -0.85), ("foot", -0.2, -0.5),
               (Crossing("knee", 0.035, _POST), Crossing("ankle", 0.04, _POST)), "gastrocnemius (biarticular)"),
    MuscleSpec("SOL", "ankle_plantarflexors", 4000.0, ("shank", -0.01, -0.4), ("foot", -0.2, -0.5),
               (Crossing("ankle", 0.04, _POST),), "soleus"),
    MuscleSpec("TA", "ankle_dorsiflexors", 800.0, ("shank", 0.0, -0.4), ("foot", 0.15, -0.8),
               (Crossing("ankle", 0.04, _ANT),), "tibialis anterior"),
)

MUSCLE_NAMES: tuple[str, ...] = tuple(m.name for m in MUSCLES)

#: MuJoCo muscle shape parameters (the defaults of MuJoCo's documentation, modeling chapter): operating
#: range of normalized length, lmin, lmax, vmax (L0/s), fpmax, fvmax; activation/deactivation time constants (s).
MUSCLE_RANGE = (0.75, 1.05)
MUSCLE_LMIN, MUSCLE_LMAX, MUSCLE_VMAX, MUSCLE_FPMAX, MUSCLE_FVMAX = 0.5, 1.6, 1.5, 1.3, 1.2
MUSCLE_TIMECONST = (0.01, 0.04)
