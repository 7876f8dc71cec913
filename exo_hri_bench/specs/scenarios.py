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

from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.io import load_json
from exo_hri_bench.specs.taskspec import MAX_EPISODE_S, check_schedule
from exo_hri_bench.validation import ConfigError, bounded, check_bounds, from_dict, require_text

#: Frequencies a reduced scenario may ask for (rad/s): inside the iCPG's reach (ω_max = 3 rad/s).
PAPER_FREQUENCY_RANGE = (0.1, 3.0)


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

    #: Energy of one pulse; 1 kJ moves ψ_ω·E by 7 rad/s, far past ω_max.
    pulse_energy_j: float = bounded(low=0.0, high=1000.0, unit="J", low_open=True)
    #: The paper's pulses come every half second; the bounds keep several per segment and at least
    #: one per 10 agent periods of the env (a pulse shorter than the 2 ms iCPG step is lost).
    pulse_period_s: float = bounded(0.5, 0.01, 10.0, "s")
    pulse_duration_s: float = bounded(0.2, 0.002, 10.0, "s")
    #: Human reaction times are 0.1–0.5 s; the bound sizes the env's delay line (200 Hz samples).
    reaction_delay_s: float = bounded(0.3, 0.0, 2.0, "s")
    energy_jitter: float = bounded(0.1, 0.0, 0.99)

    def __post_init__(self) -> None:
        check_bounds(self)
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
    #: Half width of the acceptance band about ω_d.
    band_rad_s: float = bounded(low=0.0, high=1.0, unit="rad/s", low_open=True)
    train_schedule_rad_s: tuple[float, ...]
    test_schedule_rad_s: tuple[float, ...]
    segment_s: float = bounded(10.0, 1.0, 300.0, "s")
    version: int = bounded(0, 0, 10**6, integer=True)
    description: str = ""
    #: RewardConfig overrides (rewards.py), as a physics task's ``reward``; none: the package defaults.
    reward: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require_text(self, "name", 64, nonempty=True)
        require_text(self, "description")
        self.reward_config()  # validates the overrides, naming the field
        if not isinstance(self.user, PaperUser):
            raise ConfigError(f"PaperScenario.user must be a PaperUser (got {type(self.user).__name__})")
        check_bounds(self)
        for name in ("train_schedule_rad_s", "test_schedule_rad_s"):
            check_schedule(getattr(self, name), f"PaperScenario.{name}", PAPER_FREQUENCY_RANGE)
        if len(self.train_schedule_rad_s) != len(self.test_schedule_rad_s):
            raise ConfigError("PaperScenario.train_schedule_rad_s and test_schedule_rad_s must have the same length")
        if self.segment_s * len(self.train_schedule_rad_s) > MAX_EPISODE_S:
            raise ConfigError(f"PaperScenario: an episode longer than {MAX_EPISODE_S:g} s "
                              "(segment_s × number of segments)")

    def reward_config(self) -> RewardConfig:
        """The reward constants of this scenario: the defaults with the file's overrides."""
        return RewardConfig.with_overrides(self.reward, "PaperScenario")

    def schedule(self, which: str) -> tuple[float, ...]:
        if which == "train":
            return self.train_schedule_rad_s
        if which == "test":
            return self.test_schedule_rad_s
        raise ConfigError(f"schedule must be 'train' or 'test' (got {which!r})")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "") -> PaperScenario:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: expected a JSON object (got {type(data).__name__})")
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
    data = load_json(text, source)
    try:
        return PaperScenario.from_dict(data, source=source)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from exc
