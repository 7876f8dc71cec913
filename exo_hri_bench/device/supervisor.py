"""A safety supervisor between a controller and any device: a lifecycle as ros2_control's hardware
components have it, limits on every command, a watchdog, and a record of every intervention.

States (:class:`State`): UNCONFIGURED → ``configure()`` → INACTIVE → ``activate()`` → ACTIVE;
``deactivate()`` back to INACTIVE, ``stop()`` to UNCONFIGURED. Commands are refused (never applied)
unless ACTIVE. Two states latch until ``clear_fault()`` and then ``activate()``:

* HOLD — a controlled stop that holds posture: the joints are commanded to where they were when HOLD
  began (an Indego's wearer may not be able to stand unaided, so "go limp" is not a safe state).
  Entered when the watchdog sees no valid command, or no fresh sample, for ``watchdog_periods``
  periods (10 = 50 ms at 200 Hz).
* FAULT — a command that is not finite (NaN or ±inf: never clamped into range, since a controller
  that emits one is broken) or lies far outside the joints' range (``range_tolerance``), or a
  tracking error beyond its limit; the posture is held as in HOLD.

Every finite command in ACTIVE is made safe before it is applied, in this order: clipped to the
joints' position range; its change from the last applied target limited to ``max_speed`` · dt per
period; and held so that the drive's predicted PD demand, gain · (target − q) − damping · q̇, stays
within ``torque_margin`` × the motor limit (the drive saturates at the limit itself). Each clip is
an :class:`Event` (time, cause, joint values), counted in
:meth:`status`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from exo_hri_bench.icpg.cpg import ICPG
from exo_hri_bench.icpg.targets import fourier_to_exo_targets
from exo_hri_bench.validation import ConfigError


class State(enum.Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    HOLD = "hold"
    FAULT = "fault"


#: Event causes, the keys of :meth:`SafetySupervisor.status`'s ``interventions``.
CAUSES = ("position_clip", "rate_clip", "torque_clip", "non_finite_command", "out_of_range_command",
          "tracking_error", "watchdog_command", "watchdog_sample", "refused_inactive", "physics_diverged")


@dataclass(frozen=True)
class SafetyLimits:
    """Per-joint limits (order joints.JOINTS, the model's sign convention)."""

    position_low: tuple[float, ...]
    position_high: tuple[float, ...]
    #: Largest target speed (rad/s): see :func:`gait_speed_limits`.
    max_speed: tuple[float, ...]
    #: The drive's PD law and torque limit: τ = gain · (target − q) − damping · q̇, |τ| ≤ torque_limit.
    gain: tuple[float, ...]
    damping: tuple[float, ...]
    torque_limit: tuple[float, ...]
    #: Largest |target − q| before FAULT (rad): a wearer (or an obstacle) holding the exo 29° off its
    #: command stops it.
    max_tracking_error: float = 0.5
    #: The predicted PD demand may exceed the motor limit up to this factor before the target is held:
    #: the drive saturates at its limit by itself, and the benchmark's nominal gaits ask up to 2.05×
    #: (weak_muscle, ACPG, measured) — 4× is about what the tracking limit allows (gain 300 N·m/rad ×
    #: 0.5 rad = 3× a 50 N·m drive, plus damping); beyond it a command is a jump, not a gait.
    torque_margin: float = 4.0
    #: A command beyond the position range by more than this (rad) is a FAULT, not a clip: the iCPG's
    #: references overshoot a joint's range by a little at the gait's extremes (clipped, as the drive
    #: would), a controller that asks for a pose 11° past a joint's end is broken.
    range_tolerance: float = 0.2
    #: Periods without a valid command or a fresh sample before HOLD.
    watchdog_periods: int = 10

    def __post_init__(self) -> None:
        arrays = [self.position_low, self.position_high, self.max_speed, self.gain, self.damping,
                  self.torque_limit]
        if len({len(a) for a in arrays}) != 1:
            raise ConfigError("SafetyLimits: every per-joint limit needs the same number of joints")
        if not all(math.isfinite(x) for a in arrays for x in a):
            raise ConfigError("SafetyLimits: limits must be finite")
        if any(lo >= hi for lo, hi in zip(self.position_low, self.position_high, strict=True)):
            raise ConfigError("SafetyLimits: position_low must lie below position_high")
        if min(self.max_speed) <= 0 or min(self.torque_limit) <= 0 or min(self.gain) <= 0:
            raise ConfigError("SafetyLimits: max_speed, torque_limit and gain must be positive")
        if not (self.max_tracking_error > 0 and isinstance(self.watchdog_periods, int) and self.watchdog_periods >= 1):
            raise ConfigError("SafetyLimits: max_tracking_error > 0 and watchdog_periods >= 1 required")
        if not (math.isfinite(self.torque_margin) and self.torque_margin >= 1.0):
            raise ConfigError("SafetyLimits: torque_margin must be a finite factor >= 1")
        if not (math.isfinite(self.range_tolerance) and self.range_tolerance >= 0.0):
            raise ConfigError("SafetyLimits: range_tolerance must be finite and >= 0")

    @classmethod
    def from_servo_law(cls, servo_law: dict[str, np.ndarray], max_speed: np.ndarray, **kwargs) -> SafetyLimits:
        """Limits of a device whose drives follow ``servo_law`` (``SimulatedExo.servo_law``: gain,
        bias = (0, −kp, −kv), limit, ctrl_range)."""
        rng, lim = np.asarray(servo_law["ctrl_range"]), np.asarray(servo_law["limit"])
        bias = np.asarray(servo_law["bias"])
        return cls(tuple(rng[:, 0]), tuple(rng[:, 1]), tuple(np.asarray(max_speed, float)),
                   tuple(np.asarray(servo_law["gain"], float)), tuple(-bias[:, 2]),
                   tuple(np.minimum(-lim[:, 0], lim[:, 1])), **kwargs)


def gait_speed_limits(icpg_params, margin: float = 1.5, samples: int = 720) -> np.ndarray:
    """The largest joint-reference speed the iCPG commands anywhere in the reward's safe range — its
    gait at the frequency barrier ω_max and amplitude ρ_max — times ``margin`` (rad/s per joint). A
    target that moves faster than this is not a gait the controller can mean."""
    cpg = ICPG(icpg_params)
    phase = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)[:, None] + np.asarray(icpg_params.phase_offsets)
    q = fourier_to_exo_targets(cpg.joint_references(phase, icpg_params.rho_max))
    dq_dphase = np.abs(np.diff(np.vstack([q, q[:1]]), axis=0)).max(axis=0) / (2 * np.pi / samples)
    return margin * icpg_params.omega_max * dq_dphase


@dataclass
class Event:
    """One intervention: when (device time, s), why (one of :data:`CAUSES`), and the values involved."""

    t: float
    cause: str
    values: list[float] = field(default_factory=list)


class SafetySupervisor:
    """The device-side safety logic, one call per sensor period (:meth:`step`)."""

    def __init__(self, limits: SafetyLimits, dt: float) -> None:
        if not (isinstance(limits, SafetyLimits) and dt > 0 and math.isfinite(dt)):
            raise ConfigError("SafetySupervisor needs SafetyLimits and a positive period dt")
        self.limits, self.dt = limits, float(dt)
        self._low, self._high = np.array(limits.position_low), np.array(limits.position_high)
        self._step_max = np.array(limits.max_speed) * self.dt
        self._gain, self._damping = np.array(limits.gain), np.array(limits.damping)
        self._tau_max = np.array(limits.torque_limit) * limits.torque_margin  # the demand allowed
        self.state = State.UNCONFIGURED
        self.events: list[Event] = []
        self.counts = dict.fromkeys(CAUSES, 0)
        self.fault_code: str | None = None
        self._applied: np.ndarray | None = None
        self._hold_at: np.ndarray | None = None
        self._since_command = self._since_sample = 0

    # -------------------------------------------------------------------------------- lifecycle
    def configure(self) -> None:
        if self.state is not State.UNCONFIGURED:
            raise RuntimeError(f"configure() from {self.state.value}: only from unconfigured")
        self.state = State.INACTIVE

    def activate(self, q: np.ndarray) -> None:
        """Start accepting commands from posture ``q`` (the joints' measured angles)."""
        if self.state is not State.INACTIVE:
            raise RuntimeError(f"activate() from {self.state.value}: only from inactive (clear_fault() first)")
        q = np.asarray(q, float)
        if q.shape != self._low.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"activate() needs {len(self._low)} finite joint angles (got {q!r})")
        self._applied = np.clip(q, self._low, self._high)
        self._since_command = self._since_sample = 0
        self.state = State.ACTIVE

    def deactivate(self) -> None:
        if self.state is State.ACTIVE:
            self.state = State.INACTIVE

    def stop(self) -> None:
        self.state = State.UNCONFIGURED
        self._applied = self._hold_at = None

    def hold(self, t: float, cause: str) -> None:
        """Latch HOLD now for ``cause`` (one of :data:`CAUSES`; e.g. a host gone silent), holding the
        last applied target. Nothing unless ACTIVE."""
        if self.state is State.ACTIVE:
            self._latch(t, State.HOLD, cause, [], None)

    def fault(self, t: float, cause: str) -> None:
        """Latch FAULT now for ``cause`` (the device itself failed: its physics diverged), from any
        configured state."""
        if self.state is not State.UNCONFIGURED:
            self._latch(t, State.FAULT, cause, [], None)

    def clear_fault(self) -> None:
        """Leave HOLD or FAULT for INACTIVE (then :meth:`activate`); the posture is still held until then."""
        if self.state in (State.HOLD, State.FAULT):
            self.state, self.fault_code = State.INACTIVE, None

    # ------------------------------------------------------------------------------ each period
    def step(self, t: float, q: np.ndarray | None, v: np.ndarray | None,
             command: np.ndarray | None) -> np.ndarray | None:
        """The joint targets to apply for the period starting at device time ``t``, given the fresh
        sample's angles ``q`` and velocities ``v`` (``None``: no fresh sample this period) and the
        controller's ``command`` (``None``: none arrived). ``None`` when nothing may be commanded
        (unconfigured, or inactive before any posture is known)."""
        self._since_sample = 0 if q is not None else self._since_sample + 1
        if self.state in (State.HOLD, State.FAULT, State.INACTIVE, State.UNCONFIGURED):
            if command is not None and self.state is not State.UNCONFIGURED:
                self._event(t, "refused_inactive", command)
            return self._hold_at if self.state in (State.HOLD, State.FAULT) else self._applied
        # ACTIVE
        if command is not None:
            command = np.asarray(command, float)
            if command.shape != self._low.shape or not np.all(np.isfinite(command)):
                return self._latch(t, State.FAULT, "non_finite_command", command, q)
            tol = self.limits.range_tolerance
            if np.any(command < self._low - tol) or np.any(command > self._high + tol):
                return self._latch(t, State.FAULT, "out_of_range_command", command, q)
            self._since_command = 0
        else:
            self._since_command += 1
        w = self.limits.watchdog_periods
        if self._since_command >= w:
            return self._latch(t, State.HOLD, "watchdog_command", [self._since_command], q)
        if self._since_sample >= w:
            return self._latch(t, State.HOLD, "watchdog_sample", [self._since_sample], q)
        if command is None:
            return self._applied  # the last safe target stays in force until the watchdog trips
        target = command
        clipped = np.clip(target, self._low, self._high)
        if not np.array_equal(clipped, target):
            self._event(t, "position_clip", target)
        step = np.clip(clipped - self._applied, -self._step_max, self._step_max)
        target = clipped  # (applied + (clipped − applied) is not always clipped in floating point)
        if not np.array_equal(step, clipped - self._applied):
            self._event(t, "rate_clip", clipped)
            target = self._applied + step
        if q is not None and v is not None:
            q, v = np.asarray(q, float), np.asarray(v, float)
            error = np.abs(target - q)
            if float(error.max()) > self.limits.max_tracking_error:
                return self._latch(t, State.FAULT, "tracking_error", error, q)
            # the largest target the drive can follow without its PD torque exceeding the motor limit
            lo = q + (-self._tau_max + self._damping * v) / self._gain
            hi = q + (self._tau_max + self._damping * v) / self._gain
            held = np.clip(target, np.maximum(lo, self._low), np.minimum(hi, self._high))
            if not np.array_equal(held, target):
                self._event(t, "torque_clip", target)
                target = held
        self._applied = target
        return target

    def _latch(self, t: float, state: State, cause: str, values, q) -> np.ndarray:
        self._event(t, cause, values)
        self.state, self.fault_code = state, cause
        base = self._applied if q is None else np.asarray(q, float)
        self._hold_at = None if base is None else np.clip(base, self._low, self._high)  # hold the posture
        self._applied = self._hold_at
        return self._hold_at

    def _event(self, t: float, cause: str, values) -> None:
        self.counts[cause] += 1
        self.events.append(Event(float(t), cause, [float(x) for x in np.ravel(np.asarray(values, float))]))

    def status(self) -> dict:
        """State, fault code, interventions per cause and how many periods since a command / a sample."""
        return {"state": self.state.value, "fault": self.fault_code, "interventions": dict(self.counts),
                "periods_since_command": self._since_command, "periods_since_sample": self._since_sample}


#: The state byte of SENSOR and STATUS packets: the index in this tuple.
STATES = tuple(State)


def fault_byte(code: str | None) -> int:
    """The fault byte of SENSOR and STATUS packets: 0 none, else 1 + the cause's index in CAUSES."""
    return 0 if code is None else 1 + CAUSES.index(code)


def fault_name(byte: int) -> str | None:
    return None if byte == 0 else (CAUSES[byte - 1] if byte <= len(CAUSES) else f"unknown({byte})")
