"""The reduced ("paper") scenarios: the user of the paper's Simulink set-up, as validated data.

A scenario is a JSON file in ``tasks/paper/`` (shipped as ``exo_hri_bench.tasks``). The user's
pulse sizes are **assumptions** fixed by the scenario's *definition* in the paper, not fitted to any
agent's result:

* ``weak``: "rectangular pulses of τ_HRI insufficient alone to reach their desired frequency" —
  a push so small that pushing at every opportunity for the whole 30 s episode moves the
  steady-state frequency ψ_ω·E by less than the smallest initial gap to the band
  (60 pulses × 0.275 J × 0.0072 rad/s/J = 0.12 rad/s < 1.65 − 1.5 rad/s).
* ``strong``: a single push moves ψ_ω·E by more than the band's width
  (50 J × 0.0072 = 0.36 rad/s > 2 × 0.15 rad/s).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from typing import Any

from exo_hri_bench.validation import (
    ConfigError,
    from_dict,
    require_in_range,
    require_nonnegative,
    require_positive,
)


@dataclass(frozen=True)
class PaperUser:
    """The paper's rectangular-pulse user.

    At every ``pulse_period_s`` the user compares the gait frequency they perceive (delayed by
    ``reaction_delay_s``) with their hidden desired frequency: below the band they push (E rises by
    ``pulse_energy_j`` over ``pulse_duration_s``, a rectangular torque pulse), above it they resist
    (E falls by as much), inside it they relax. Each pulse's energy is scaled by a factor drawn
    uniformly from [1 − jitter, 1 + jitter]; the first pulse's timing is drawn uniformly within a
    period. Both draws come from the env's seeded generator.
    """

    pulse_energy_j: float
    pulse_period_s: float = 0.5
    pulse_duration_s: float = 0.2
    reaction_delay_s: float = 0.3
    energy_jitter: float = 0.1

    def __post_init__(self) -> None:
        require_positive(self, "pulse_energy_j", "pulse_period_s", "pulse_duration_s")
        require_nonnegative(self, "reaction_delay_s")
        require_in_range(self, "energy_jitter", 0.0, 0.99)
        if self.pulse_duration_s > self.pulse_period_s:
            raise ConfigError(
                f"PaperUser.pulse_duration_s ({self.pulse_duration_s}) must be <= pulse_period_s "
                f"({self.pulse_period_s})"
            )


@dataclass(frozen=True)
class PaperScenario:
    """A paper scenario: acceptance band, desired-frequency schedules and the user."""

    name: str
    user: PaperUser
    band_rad_s: float
    train_schedule_rad_s: tuple[float, ...]
    test_schedule_rad_s: tuple[float, ...]
    segment_s: float = 10.0
    version: int = 0
    description: str = ""

    def __post_init__(self) -> None:
        require_positive(self, "band_rad_s", "segment_s")
        for field in ("train_schedule_rad_s", "test_schedule_rad_s"):
            sched = getattr(self, field)
            if len(sched) == 0:
                raise ConfigError(f"PaperScenario.{field} must not be empty")
            if not all(isinstance(w, int | float) and 0.0 < float(w) < 10.0 for w in sched):
                raise ConfigError(f"PaperScenario.{field} must hold frequencies in (0, 10) rad/s (got {sched!r})")

    def schedule(self, which: str) -> tuple[float, ...]:
        if which == "train":
            return self.train_schedule_rad_s
        if which == "test":
            return self.test_schedule_rad_s
        raise ConfigError(f"schedule must be 'train' or 'test' (got {which!r})")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "") -> PaperScenario:
        d = dict(data)
        if "user" not in d:
            raise ConfigError(f"{source}: missing field 'user'")
        d["user"] = from_dict(PaperUser, d["user"], source=f"{source} user")
        for key in ("train_schedule_rad_s", "test_schedule_rad_s"):
            if key in d:
                if not isinstance(d[key], list | tuple):
                    raise ConfigError(f"{source}: field {key!r} must be a list")
                d[key] = tuple(d[key])
        return from_dict(cls, d, source=source)


PAPER_SCENARIOS: tuple[str, ...] = ("weak", "strong")


def load_paper_scenario(name: str) -> PaperScenario:
    """Load and validate ``tasks/paper/<name>.json``; errors name the file and the field."""
    if name not in PAPER_SCENARIOS:
        raise ConfigError(f"unknown paper scenario {name!r}; valid: {list(PAPER_SCENARIOS)}")
    path = resources.files("exo_hri_bench.tasks").joinpath("paper", f"{name}.json")
    return parse_paper_scenario(path.read_text(), source=f"tasks/paper/{name}.json")


def parse_paper_scenario(text: str, source: str = "<string>") -> PaperScenario:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{source}: not valid JSON ({exc})") from exc
    try:
        return PaperScenario.from_dict(data, source=source)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from exc
