"""A simulated user who acts through their muscles.

The user has a desired gait (the nominal gait at their own desired frequency, phase-locked to where
they start) and asks for joint torques that pull their legs toward it (a PD law with an effort gain).
Muscle excitations come from a muscle-redundancy solve at a physiological rate: bounded least
squares ``min ‖R F u − τ_des‖² + λ‖u‖²`` over ``u ∈ [0, 1]`` (:mod:`exo_hri_bench.user.redundancy`), with
``R`` the current moment arms and ``F`` the muscles' active force capacity at their present length and
velocity (F_max × strength × force–length–velocity), so a weak user truly cannot produce what a strong
one can. Excitations reach the muscles after a neural delay.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from exo_hri_bench.icpg.gait import HIP, KNEE
from exo_hri_bench.model.physics import HUMAN_JOINT_ORDER
from exo_hri_bench.user.fatigue import FatigueConfig, MuscleFatigue
from exo_hri_bench.user.redundancy import MuscleRedundancySolver
from exo_hri_bench.validation import ConfigError, bounded, check_bounds

#: Rate of the muscle-redundancy solve (Hz): from 1 Hz to the 200 Hz physics rate (a faster solve
#: than the physics would repeat itself; the loop divides the physics rate by it).
SOLVE_RATE_HZ = (1.0, 200.0)
#: Neural delay to the muscles (s): physiological delays are 10–100 ms; the bound sizes the
#: excitation delay line.
NEURAL_DELAY_S = (0.0, 0.2)
#: λ of the redundancy solve: with λ = 0 the least-squares problem is singular where muscles are
#: redundant and the solve diverges within a few steps; above 1 effort outweighs torque error.
EFFORT_WEIGHT = (1e-4, 1.0)


@dataclass(frozen=True)
class IntentConfig:
    """How the user acts. Gains and rates are assumptions."""

    #: Desired gait frequency (rad/s of gait phase); the iCPG's reach ends at ω_max = 3 rad/s.
    desired_frequency: float = bounded(1.8, 0.0, 3.0, "rad/s", low_open=True)
    #: PD gains of the desired joint torque (N·m/rad, N·m·s/rad), scaled by ``effort``.
    kp: float = bounded(60.0, 0.0, 1000.0, "N·m/rad")
    kd: float = bounded(4.0, 0.0, 100.0, "N·m·s/rad")
    effort: float = bounded(1.0, 0.0, 10.0)
    #: Rate of the muscle-redundancy solve and neural delay: see :data:`SOLVE_RATE_HZ` and
    #: :data:`NEURAL_DELAY_S`.
    rate_hz: float = bounded(100.0, *SOLVE_RATE_HZ, "Hz")
    neural_delay_s: float = bounded(0.02, *NEURAL_DELAY_S, "s")
    #: Regularization λ of the activation effort (see :data:`EFFORT_WEIGHT`).
    effort_weight: float = bounded(1e-2, *EFFORT_WEIGHT)

    def __post_init__(self) -> None:
        check_bounds(self)


class GaitIntentUser:
    """Computes the user's muscle excitations from their desired gait; call :meth:`control` each step."""

    def __init__(self, physics, config: IntentConfig | None = None, phase: float = 0.0) -> None:
        self.config = config or IntentConfig()
        self._phys = physics
        m = physics.model
        dt = float(m.opt.timestep)
        self._every = max(1, round(1.0 / (self.config.rate_hz * dt)))
        self._delay = deque([np.zeros(len(physics.muscle_names))] * (1 + round(self.config.neural_delay_s / dt)))
        self._phase = phase
        self._dt = dt
        self._k = 0
        self._solver = MuscleRedundancySolver(physics, self.config.effort_weight)
        self.desired_torque = np.zeros(len(HUMAN_JOINT_ORDER))
        self._excitation = np.zeros(len(physics.muscle_names))

    def desired_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Desired human joint angles and velocities (order HUMAN_JOINT_ORDER; knee flexion positive)."""
        w = self.config.desired_frequency
        out_q, out_v = [], []
        for offset in (0.0, np.pi):  # left, right
            phi = self._phase + offset
            out_q += [float(HIP(phi)), -float(KNEE(phi)), 0.0]
            out_v += [float(HIP.derivative(phi)) * w, -float(KNEE.derivative(phi)) * w, 0.0]
        return np.array(out_q), np.array(out_v)

    def control(self) -> None:
        """Advance the user's clock one physics step and write (delayed) excitations."""
        c, ph = self.config, self._phys
        if self._k % self._every == 0:
            q_d, v_d = self.desired_angles()
            q, v = ph.human_joint_angles(), ph.human_joint_velocities()
            self.desired_torque = c.effort * (c.kp * (q_d - q) + c.kd * (v_d - v))
            self._excitation = self._solver.solve(self.desired_torque)
        self._delay.append(self._excitation)
        ph.set_muscle_excitations(self._delay.popleft())
        self._phase += c.desired_frequency * self._dt
        self._k += 1



#: The bands a user may have (rad/s): see InteractingUser's ``band_rad_s``.
BAND_RANGE_RAD_S = (0.005, 1.0)


def pulse_direction(seen: float, desired: float, band: float) -> float:
    """The user's decision, the benchmark's one pulse rule: +1 (assist) if the cadence they perceive is
    below their desired frequency by more than the band, −1 (resist) if above it by more, 0 (relax)
    inside. The reduced env's user and this one share it; the compiled plant (csrc/plant.c) states it
    in C, held to this by the plant tests."""
    return 1.0 if seen < desired - band else -1.0 if seen > desired + band else 0.0


@dataclass(frozen=True)
class InteractionConfig:
    """How an interacting user pushes (paper Sec. IV-A, on physics). Torques and timing are assumptions.

    Every ``pulse_period_s`` the user compares the gait frequency they perceive (delayed by
    ``reaction_delay_s``) with their hidden desired frequency: below the band they *assist* for
    ``pulse_duration_s`` (a torque along each hip and knee's motion, positive interaction power),
    above it they *resist* (against the motion), inside it (``band_rad_s`` either side) they relax. The
    torque they ask for is ``effort_nm`` per joint, shaped by tanh(q̇ / ``velocity_scale``) so it follows
    the motion;
    what their muscles deliver is limited by their strength through the redundancy solve.
    """

    #: Torque asked of each hip and knee while pushing (N·m), before the muscles limit it; the bound
    #: is above the strongest muscles' peak isometric torque (≈ 300 N·m at the hip).
    effort_nm: float = bounded(20.0, 0.0, 500.0, "N·m")
    #: Half width of the cadence error the user accepts without acting (rad/s): at least 0.005 rad/s
    #: (0.3 % of a walking cadence; no person walks more steadily, and a narrower band is one no gait
    #: can stay in between two sensor periods), at most 1 rad/s.
    band_rad_s: float = bounded(0.05, *BAND_RANGE_RAD_S, "rad/s")
    velocity_scale_rad_s: float = bounded(0.3, 0.0, 10.0, "rad/s", low_open=True)
    #: Pulse timing: at least one physics step long, at most a segment.
    pulse_period_s: float = bounded(0.5, 0.01, 10.0, "s")
    pulse_duration_s: float = bounded(0.2, 0.005, 10.0, "s")
    #: Delay with which the user perceives the exo's cadence; human reaction times are 0.1–0.5 s and
    #: the bound sizes the perception buffer.
    reaction_delay_s: float = bounded(0.3, 0.0, 2.0, "s")
    #: Rate of the muscle-redundancy solve and the neural delay to the muscles.
    rate_hz: float = bounded(100.0, *SOLVE_RATE_HZ, "Hz")
    neural_delay_s: float = bounded(0.02, *NEURAL_DELAY_S, "s")
    #: λ of the redundancy solve (activation effort against torque error).
    effort_weight: float = bounded(1e-2, *EFFORT_WEIGHT)
    #: Muscle fatigue (3CC-r, :mod:`exo_hri_bench.user.fatigue`); ``None`` for a user who never tires. The
    #: 3CC-r recruitment controller adds its own lag (1/L_D = 0.1 s) on top of the activation dynamics.
    fatigue: FatigueConfig | None = None

    def __post_init__(self) -> None:
        name = type(self).__name__
        if self.fatigue is not None and not isinstance(self.fatigue, FatigueConfig):
            raise ConfigError(f"{name}.fatigue must be a FatigueConfig or None")
        check_bounds(self)
        if self.pulse_duration_s > self.pulse_period_s:
            raise ConfigError(f"{name}.pulse_duration_s ({self.pulse_duration_s}) must be <= pulse_period_s "
                              f"({self.pulse_period_s})")


#: Largest step count of a user's clock (an interval, a delay line): far above what the configs'
#: bounds allow (10 s at 0.1 ms is 1e5) and far below a C int.
MAX_STEP_COUNT = 10**6
#: The counts a divisor is made of (a zero would divide by zero); the others may be 0 (no delay).
_DIVISORS = ("every", "period", "pulse")


def check_step_counts(counts: dict[str, int], owner: str) -> dict[str, int]:
    """``counts`` unchanged when each is an int in [1 or 0, MAX_STEP_COUNT]; a ConfigError naming it otherwise."""
    for name, value in counts.items():
        low = 1 if name in _DIVISORS else 0
        if not (isinstance(value, int) and low <= value <= MAX_STEP_COUNT):
            raise ConfigError(f"{owner}: the user's {name} of {value!r} physics steps is outside [{low}, "
                              f"{MAX_STEP_COUNT}]")
    return counts


class InteractingUser:
    """Pushes or resists the exo through the muscles, in pulses, toward a hidden desired frequency."""

    def __init__(self, physics, config: InteractionConfig) -> None:
        self.config = c = config
        self.band = c.band_rad_s
        self._phys = physics
        dt = float(physics.model.opt.timestep)
        self._dt = dt
        self._every = max(1, round(1.0 / (c.rate_hz * dt)))
        self._period = max(1, round(c.pulse_period_s / dt))
        self._pulse = max(1, round(c.pulse_duration_s / dt))
        self._perception = max(0, round(c.reaction_delay_s / dt))
        self._neural = max(0, round(c.neural_delay_s / dt))
        check_step_counts(self.step_counts(), "InteractingUser")
        self._solver = MuscleRedundancySolver(physics, c.effort_weight)
        # hips and knees act; ankles relax (order HUMAN_JOINT_ORDER)
        self._acting = np.array([j.split("_", 1)[1] in ("hip", "knee") for j in HUMAN_JOINT_ORDER], float)

    @property
    def solver(self) -> MuscleRedundancySolver:
        """The muscle-redundancy solve this user runs (its muscle curves and legs)."""
        return self._solver

    @property
    def acting_joints(self) -> np.ndarray:
        """1 for the joints the user pushes with (hips and knees), 0 for the ankles; HUMAN_JOINT_ORDER."""
        return self._acting

    @property
    def dt(self) -> float:
        """The physics step the user acts at (s)."""
        return self._dt

    def step_counts(self) -> dict[str, int]:
        """The user's clock in physics steps: solve interval, pulse period and length, delays."""
        return {"every": self._every, "period": self._period, "pulse": self._pulse,
                "perception": self._perception, "neural": self._neural}

    def reset(self, omega0: float, rng: np.random.Generator) -> None:
        """A new episode: the cadence the user last perceived is ``omega0``, their first pulse decision
        falls at a step drawn from ``rng`` within the first pulse period, their muscles are rested. The
        per-step behaviour (the class docstring's) runs in the compiled plant (csrc/plant.c), which
        starts from this state."""
        self.omega0 = float(omega0)
        self.first_pulse_step = int(rng.integers(0, self._period))
        self._solver.reset()
        n = len(self._solver.capacity)
        self.fatigue = MuscleFatigue(n, self.config.fatigue) if self.config.fatigue is not None else None
