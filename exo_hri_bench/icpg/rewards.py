"""The iCPG reward, paper eqs. (11)–(13), as a pure function returning every term by name.

    R = −(K_E [E − E_avg]² + K_ω [ω − ω_avg]² + K_ω̈ ω̈² + R_P + R_E) + R_F
    R_P = P_P  if ω ∉ [ω_min, ω_max] or ρ ∉ [ρ_min, ρ_max], else 0
    R_E = P_E  if E(t) − E(t − τ_E) > ε_E, else 0          (``jump_detector="signed"``, eq. 13 as printed)
    R_E = P_E  if |E(t) − E(t − τ_E)| > ε_E, else 0        (``jump_detector="absolute"``, the default)
    R_E = P_E · |E(t) − E(t − τ_E)| / ε_E                    (``jump_detector="graded"``: weak_muscle)
    τ_E = 0.05 s (paper Sec. IV), or one gait cycle 2π/ω(t) (``jump_delay_cycles=1``, the physics tasks)
    R_F = K_F · s · [ω(t) − ω(t − Δt)],  s = sign(E(t) − E(t − τ_E)) if |E(t) − E(t − τ_E)| > ε_E, else 0

R_F (``k_follow``, *interaction following*; 0, so absent, unless a task sets it) is this benchmark's
addition, not the paper's: it credits the gait for moving, over the last agent period Δt, the way
the user's detected interaction points (up while they push, down while they resist) and debits it
for moving against them. Why: eq. (13) counts that the user had to interact, not what the exo did
about it, so while a weak user's pushes alone cannot reach the band every policy that misses the
band pays the same R_E, and the reward is flat exactly where a weak user needs amplifying (on the
reduced weak scenario every gain from 0.01 to 1.43 returns −240.0 to −240.2, and what differs, the
K_ω and K_ω̈ terms' preference for a still gait, ranks them against the score). R_F reads only what
eq. (13) reads, the detector, and ω: it is deployable. Calibration per task: docs/calibration.md.

Why the default departs from eq. (13) as printed: the paper's text says R_E "penalizes based on the
number of interactions that a user has applied", and a user who *resists* interacts as much as one
who pushes. The signed form is also exploitable: on the weak scenario TD3 learned to hold E_eff near
its ceiling so the gait ran above every desired frequency — the user then only resists, which the
signed detector never penalizes (see docs/paper.md). The signed form stays
available for faithful comparisons. The graded form weighs each interaction by its size in units of
ε_E instead of counting it: for the weak user, whose pushes are small, the count ranks policies
unlike the score and the size ranks them like it (docs/calibration.md, "Alignment").

The paper publishes none of the constants; the defaults below are **assumptions** chosen so each
term is of order one in the scenarios of this benchmark. Terms are returned as signed contributions
whose sum is the reward, each ≤ 0 but R_F, which is positive when the gait follows the user.

``kind="tracking"`` is a **privileged** research reward, never the default: R = −K_track (ω − ω_d)² −
R_P, which reads the user's hidden desired frequency ω_d (as the oracle agent does). It tells a
learning problem from a reward problem — can the learner track when told the target? — and is not
a method: a device has no ω_d.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from exo_hri_bench.icpg.gait import NOMINAL_HIP_AMPLITUDE_DEG
from exo_hri_bench.validation import (
    ConfigError,
    bounded,
    check_bounds,
    replace_checked,
    require_choice,
    require_less,
)

#: Stable names of the reward terms (keys of :func:`reward_terms`).
TERM_NAMES: tuple[str, ...] = (
    "energy_deviation",
    "frequency_deviation",
    "frequency_acceleration",
    "safety",
    "interaction_jump",
    "interaction_following",
    "tracking",
)
#: ``RewardConfig.jump_detector``: how eq. (13)'s interaction term reads E(t) − E(t − τ_E).
JUMP_DETECTORS = ("absolute", "signed", "graded")
#: ``RewardConfig.kind``: the iCPG reward of eqs. (11)–(13), or the privileged tracking reward.
REWARD_KINDS = ("icpg", "tracking")


@dataclass(frozen=True)
class RewardConfig:
    """Constants of eqs. (11)–(13). All are assumptions except τ_E = 0.05 s (paper Sec. IV)."""

    #: K_E (1/J²): a 100 J swing of E about its average costs 0.1 per step. Chosen on the training
    #: schedules so no term swamps the others: at 1e-4 the strong user's swings of hundreds of J made
    #: this term ~10× all others, and the reward then preferred a gain (0.5) that tracks worse than
    #: the 0.2–0.3 the other terms prefer (docs/paper.md).
    k_energy: float = bounded(1e-5, 0.0, 1.0, "1/J²")
    #: K_ω ((s/rad)²): a 0.3 rad/s change of ω from its average costs 0.09 per step.
    k_omega: float = bounded(1.0, 0.0, 100.0, "(s/rad)²")
    #: K_ω̈ ((s²/rad)²).
    k_omega_ddot: float = bounded(0.01, 0.0, 100.0, "(s²/rad)²")
    #: P_P, safety penalty.
    safety_penalty: float = bounded(5.0, 0.0, 100.0)
    #: P_E, interaction-jump penalty; the largest per-step term, since the paper makes it "the most
    #: critical" one for weak users (Sec. IV-A.1): every sample in which the user has to push costs 2.
    jump_penalty: float = bounded(2.0, 0.0, 100.0)
    #: ε_E, jump threshold on E(t) − E(t − τ_E) (J).
    jump_threshold_j: float = bounded(0.01, 0.0, 1000.0, "J")
    #: τ_E, delay of the step detector (s); paper Sec. IV. The bound (a few gait cycles) sizes the
    #: detector's delay line.
    jump_delay_s: float = bounded(0.05, 0.0, 10.0, "s")
    #: τ_E in gait cycles (phase-locked: τ_E = cycles · 2π/ω(t)); 0 uses ``jump_delay_s``. The physics
    #: tasks use one cycle, over which the energy a relaxed user's limbs trade with the exo cancels
    #: (energy.StepDetector, docs/calibration.md).
    jump_delay_cycles: float = bounded(0.0, 0.0, 3.0, "cycles")
    #: ``"absolute"`` counts pushes and resistance; ``"signed"`` is eq. (13) as printed (pushes only);
    #: ``"graded"`` weighs each by |ΔE| / ε_E.
    jump_detector: str = "absolute"
    #: Safe gait-frequency range [ω_min, ω_max] (rad/s).
    omega_min: float = bounded(1.0, 0.0, 10.0, "rad/s", low_open=True)
    omega_max: float = bounded(2.6, 0.0, 10.0, "rad/s", low_open=True)
    #: Safe amplitude range [ρ_min, ρ_max] (deg of hip peak-to-peak).
    rho_min: float = bounded(0.8 * NOMINAL_HIP_AMPLITUDE_DEG, 0.0, 180.0, "deg", low_open=True)
    rho_max: float = bounded(1.1 * NOMINAL_HIP_AMPLITUDE_DEG, 0.0, 180.0, "deg", low_open=True)
    #: K_F (1/(rad/s)), the interaction-following credit R_F (see the module): 0, the paper's reward,
    #: unless a task sets it; at 10 a gait that follows a push by 0.1 rad/s earns 1, half an R_E.
    k_follow: float = bounded(0.0, 0.0, 1000.0, "1/(rad/s)")
    #: ``"icpg"`` (eqs. 11–13, the default) or ``"tracking"`` (privileged: reads ω_d; see the module).
    kind: str = "icpg"
    #: K_track ((s/rad)²) of the tracking reward: a 0.3 rad/s miss costs 0.09 per step.
    k_tracking: float = bounded(1.0, 0.0, 100.0, "(s/rad)²")

    def __post_init__(self) -> None:
        check_bounds(self)
        require_less(self, "omega_min", "omega_max")
        require_less(self, "rho_min", "rho_max")
        require_choice(self, "jump_detector", JUMP_DETECTORS)
        if self.jump_detector == "graded" and not self.jump_threshold_j > 0:
            raise ConfigError("RewardConfig: the graded detector divides by jump_threshold_j, which must be > 0")
        require_choice(self, "kind", REWARD_KINDS)

    @classmethod
    def with_overrides(cls, overrides: Mapping[str, Any], owner: str) -> RewardConfig:
        """The defaults with a task file's ``reward`` block; an unknown field, a bad value or a block that
        is not a mapping is a ConfigError naming it (``owner``: who holds the block, for the message)."""
        if not isinstance(overrides, Mapping):
            raise ConfigError(f"{owner}.reward must be a mapping of RewardConfig fields")
        return replace_checked(cls(), **overrides)

    @property
    def privileged(self) -> bool:
        """True when the reward reads hidden state (ω_d): for research, never a leaderboard's reward."""
        return self.kind == "tracking"


def reward_terms(
    energy: float,
    energy_avg: float,
    omega: float,
    omega_avg: float,
    omega_ddot: float,
    rho: float,
    energy_jump: float,
    cfg: RewardConfig,
    omega_desired: float | None = None,
    omega_step: float = 0.0,
) -> dict[str, float]:
    """Each term of eq. (11), and R_F, as a signed contribution; their sum is the reward. With
    ``cfg.kind == "tracking"`` only the safety and tracking terms are non-zero.

    Args:
        energy, energy_avg: E(t) and its moving average (J).
        omega, omega_avg: ω(t) and its moving average (rad/s).
        omega_ddot: ω̈(t) (rad/s²).
        rho: ρ(t) (deg).
        energy_jump: E(t) − E(t − τ_E) (J).
        omega_desired: the hidden ω_d (rad/s); read only by the tracking reward.
        omega_step: ω(t) − ω(t − Δt) over the last agent period (rad/s); read only by R_F.
    """
    unsafe = not (cfg.omega_min <= omega <= cfg.omega_max and cfg.rho_min <= rho <= cfg.rho_max)
    safety = -cfg.safety_penalty if unsafe else 0.0
    if cfg.kind == "tracking":
        if omega_desired is None:
            raise ValueError("the tracking reward needs omega_desired")
        return {**dict.fromkeys(TERM_NAMES, 0.0), "safety": safety,
                "tracking": -cfg.k_tracking * (omega - omega_desired) ** 2}
    jump = energy_jump if cfg.jump_detector == "signed" else abs(energy_jump)
    if cfg.jump_detector == "graded":
        interaction = -cfg.jump_penalty * jump / cfg.jump_threshold_j
    else:
        interaction = -cfg.jump_penalty if jump > cfg.jump_threshold_j else 0.0
    # the detector's sign whatever jump_detector weighs: the direction the user asks for
    direction = math.copysign(1.0, energy_jump) if abs(energy_jump) > cfg.jump_threshold_j else 0.0
    return {
        "energy_deviation": -cfg.k_energy * (energy - energy_avg) ** 2,
        "frequency_deviation": -cfg.k_omega * (omega - omega_avg) ** 2,
        "frequency_acceleration": -cfg.k_omega_ddot * omega_ddot**2,
        "safety": safety,
        "interaction_jump": interaction,
        "interaction_following": cfg.k_follow * direction * omega_step,
        "tracking": 0.0,
    }


def total_reward(terms: dict[str, float]) -> float:
    return float(sum(terms[name] for name in TERM_NAMES))
