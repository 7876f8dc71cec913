"""Benchmark task definitions on physics: data files in ``tasks/indego/``, loaded and validated.

A task file says who the users are (one :class:`~exo_hri_bench.user.profile.UserProfile`, or a
:class:`~exo_hri_bench.user.profile.UserDistribution` for training plus a versioned file of held-out
evaluation users), what they want (the hidden desired-frequency schedule: fixed train/test lists as in
the paper, or random segments), and how long an episode lasts. Errors name the file and the field.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np

from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.io import load_json
from exo_hri_bench.specs import TASK_FILES
from exo_hri_bench.user.interacting import BAND_RANGE_RAD_S
from exo_hri_bench.user.profile import UserDistribution, UserProfile
from exo_hri_bench.validation import (
    ConfigError,
    bounded,
    check_bounds,
    from_dict,
    is_real,
    require_text,
)

SPLITS = ("train", "test")
#: Mixed into the seed of the test split's schedule generator: a fixed constant, so the test stream is
#: reproducible and independent of the training split's.
TEST_SALT = 0x7E57
#: Gait frequencies a schedule may ask for (rad/s): inside the reward's safe range (rewards.py).
FREQUENCY_RANGE = (1.0, 2.6)
#: Most segments an episode may have, and the longest episode (s): the loop records every 200 Hz
#: sample of an episode, so these cap its memory (600 s ≈ 120 000 samples, tens of MB).
MAX_SEGMENTS = 20
MAX_EPISODE_S = 600.0
#: The largest min_change of a random schedule as a fraction of (high − low): at most 0.4 leaves every
#: draw an acceptance probability of at least 0.2, whatever the previous frequency.
MAX_CHANGE_FRACTION = 0.4
#: Rejection-sampling tries per draw; at acceptance ≥ 0.2 all of them fail with probability < 1e-96.
_MAX_TRIES = 1000


@dataclass(frozen=True)
class RandomSchedule:
    """Piecewise-constant ω_d: ``n_segments`` draws, uniform in [low, high], each at least
    ``min_change`` away from the previous one (and from Ω for the first: the user must act).

    Optionally per episode too: each segment's length uniform in [``min_segment_s``,
    ``max_segment_s``] on the agent's 0.1 s grid (the change times), and the user's band uniform in
    [``min_band_rad_s``, ``max_band_rad_s``]; 0 leaves the task's ``segment_s`` and the user's band."""

    n_segments: int = bounded(3, 1, MAX_SEGMENTS, integer=True)
    low: float = bounded(1.6, *FREQUENCY_RANGE, "rad/s")
    high: float = bounded(2.3, *FREQUENCY_RANGE, "rad/s")
    min_change: float = bounded(0.15, 0.0, FREQUENCY_RANGE[1] - FREQUENCY_RANGE[0], "rad/s")
    min_segment_s: float = bounded(0.0, 0.0, 300.0, "s")
    max_segment_s: float = bounded(0.0, 0.0, 300.0, "s")
    min_band_rad_s: float = bounded(0.0, 0.0, BAND_RANGE_RAD_S[1], "rad/s")
    max_band_rad_s: float = bounded(0.0, 0.0, BAND_RANGE_RAD_S[1], "rad/s")

    def __post_init__(self) -> None:
        check_bounds(self)
        if not self.low < self.high:
            raise ConfigError(f"RandomSchedule.low ({self.low}) must be < high ({self.high})")
        for what, lo, hi, floor in (("segment_s", self.min_segment_s, self.max_segment_s, 1.0),
                                    ("band_rad_s", self.min_band_rad_s, self.max_band_rad_s, BAND_RANGE_RAD_S[0])):
            if (lo == 0.0) != (hi == 0.0) or (lo and not floor <= lo <= hi):
                raise ConfigError(f"RandomSchedule.min_{what} and max_{what} must both be 0 (not drawn) or "
                                  f"{floor} <= min <= max (got {lo}, {hi})")
        if self.min_change > MAX_CHANGE_FRACTION * (self.high - self.low) + 1e-9:
            # a larger change can leave no frequency far enough from the previous one: draw() would hang
            raise ConfigError(f"RandomSchedule.min_change ({self.min_change}) must be <= {MAX_CHANGE_FRACTION} × "
                              f"(high − low) = {MAX_CHANGE_FRACTION * (self.high - self.low):.4g} rad/s")

    def draw(self, rng: np.random.Generator, start: float) -> tuple[float, ...]:
        out, prev = [], start
        for _ in range(self.n_segments):
            for _ in range(_MAX_TRIES):  # rejection sampling, accepted with probability >= 0.2 (above)
                w = float(rng.uniform(self.low, self.high))
                if abs(w - prev) >= self.min_change:
                    break
            else:
                raise RuntimeError(f"RandomSchedule.draw: no frequency {self.min_change} rad/s from {prev} in "
                                   f"{_MAX_TRIES} tries (the validation above rules this out)")
            out.append(round(w, 4))
            prev = w
        return tuple(out)

    def draw_lengths(self, rng: np.random.Generator) -> tuple[float, ...] | None:
        """Each segment's length (s) on the 0.1 s grid, or None when the task's ``segment_s`` holds."""
        if not self.max_segment_s:
            return None
        lo, hi = round(self.min_segment_s * 10), round(self.max_segment_s * 10)
        return tuple(int(k) / 10 for k in rng.integers(lo, hi + 1, size=self.n_segments))

    def draw_band(self, rng: np.random.Generator) -> float | None:
        """The user's band this episode (rad/s), or None when the user's own holds."""
        if not self.max_band_rad_s:
            return None
        return round(float(rng.uniform(self.min_band_rad_s, self.max_band_rad_s)), 4)


@dataclass(frozen=True)
class EpisodeDraw:
    """What a task drew for one episode: ω_d per segment, the segments' lengths (one for all, or one
    each) and the user's band (None: the profile's)."""

    schedule: tuple[float, ...]
    segment_s: float | tuple[float, ...]
    band_rad_s: float | None = None

    @property
    def duration_s(self) -> float:
        return float(np.sum(np.broadcast_to(self.segment_s, (len(self.schedule),))))


@dataclass(frozen=True)
class TaskSpec:
    """One benchmark task. ``user`` or ``users`` is set; ``train_schedule``/``test_schedule`` or
    ``random_schedule`` is set."""

    name: str
    version: int = bounded(low=0, high=10**6, integer=True)
    description: str
    segment_s: float = bounded(low=1.0, high=300.0, unit="s")
    user: UserProfile | None = None
    users: UserDistribution | None = None
    heldout_users: tuple[UserProfile, ...] = ()
    heldout_file: str = ""
    train_schedule: tuple[float, ...] = ()
    test_schedule: tuple[float, ...] = ()
    random_schedule: RandomSchedule | None = None
    #: RewardConfig overrides (rewards.py).
    reward: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require_text(self, "name", 64, nonempty=True)
        require_text(self, "description")
        check_bounds(self)
        for key, cls in (("user", UserProfile), ("users", UserDistribution), ("random_schedule", RandomSchedule)):
            if getattr(self, key) is not None and not isinstance(getattr(self, key), cls):
                raise ConfigError(f"TaskSpec.{key} must be a {cls.__name__} (got {type(getattr(self, key)).__name__})")
        require_text(self, "heldout_file", 255)
        self.reward_config()  # validates the overrides, naming the field
        if (self.user is None) == (self.users is None):
            raise ConfigError("TaskSpec needs exactly one of 'user' and 'users'")
        if self.users is not None and not self.heldout_users:
            raise ConfigError("TaskSpec with a user distribution needs 'heldout_file' of evaluation users")
        fixed = bool(self.train_schedule) or bool(self.test_schedule)
        if fixed == (self.random_schedule is not None):
            raise ConfigError("TaskSpec needs either train_schedule and test_schedule, or random_schedule")
        if fixed:
            for key in ("train_schedule", "test_schedule"):
                check_schedule(getattr(self, key), f"TaskSpec.{key}", FREQUENCY_RANGE)
            if len(self.train_schedule) != len(self.test_schedule):
                raise ConfigError("TaskSpec.train_schedule and test_schedule must have the same length")
        if self.duration_s > MAX_EPISODE_S:
            raise ConfigError(f"TaskSpec: an episode of {self.n_segments} segments × {self.segment_s} s exceeds "
                              f"{MAX_EPISODE_S:g} s (segment_s × number of segments)")

    def reward_config(self) -> RewardConfig:
        """The reward constants of this task: the defaults with the file's overrides."""
        return RewardConfig.with_overrides(self.reward, "TaskSpec")

    @property
    def first_user(self) -> UserProfile:
        """The task's one user, or its first held-out wearer (who a standalone device session and the
        episode's first build wear)."""
        return self.user if self.user is not None else self.heldout_users[0]

    @property
    def n_segments(self) -> int:
        return self.random_schedule.n_segments if self.random_schedule else len(self.train_schedule)

    @property
    def duration_s(self) -> float:
        """The longest episode the task can draw (s)."""
        longest = self.random_schedule.max_segment_s if self.random_schedule else 0.0
        return max(self.segment_s, longest) * self.n_segments

    def episode(self, split: str, rng: np.random.Generator, start: float) -> EpisodeDraw:
        """Everything an episode of ``split`` draws about what the user wants: ω_d per segment, then
        the segments' lengths and the band where the task draws them.

        The test split draws from a child of ``rng`` salted by the split: with one user for both
        splits (changing_intent) a seed would otherwise mean the same episode on both, and a
        train/test comparison (``bench intent``, ``bench alignment``) would measure one split twice.
        The training split draws from ``rng`` itself."""
        if split not in SPLITS:
            raise ConfigError(f"split must be one of {SPLITS} (got {split!r})")
        rs = self.random_schedule
        if rs is None:
            return EpisodeDraw(self.train_schedule if split == "train" else self.test_schedule, self.segment_s)
        if split == "test":
            rng = np.random.default_rng([int(rng.integers(2**63)), TEST_SALT])
        sched = rs.draw(rng, start)
        lengths = rs.draw_lengths(rng)
        return EpisodeDraw(sched, self.segment_s if lengths is None else lengths, rs.draw_band(rng))

    def schedule(self, split: str, rng: np.random.Generator, start: float) -> tuple[float, ...]:
        """ω_d per segment for an episode of ``split``: :meth:`episode`'s schedule."""
        return self.episode(split, rng, start).schedule

    def episode_user(self, split: str, rng: np.random.Generator, index: int | None = None) -> UserProfile:
        """The user of an episode: the task's user, a draw from the training distribution, or
        held-out user ``index`` (cycled by episode when ``None`` is given with a seeded draw)."""
        if self.user is not None:
            return self.user
        if split == "train":
            return self.users.sample(rng)
        i = int(rng.integers(len(self.heldout_users))) if index is None else index
        if not 0 <= i < len(self.heldout_users):
            raise ConfigError(f"held-out user index {i} out of range (task {self.name!r} has "
                              f"{len(self.heldout_users)})")
        return self.heldout_users[i]


def check_schedule(sched: Any, owner: str, frequency_range: tuple[float, float]) -> None:
    """A desired-frequency schedule: 1 to ``MAX_SEGMENTS`` real numbers inside ``frequency_range`` (rad/s)."""
    lo, hi = frequency_range
    if not (isinstance(sched, tuple) and 1 <= len(sched) <= MAX_SEGMENTS
            and all(is_real(w) and lo <= w <= hi for w in sched)):
        raise ConfigError(f"{owner} must be a list of 1 to {MAX_SEGMENTS} frequencies in [{lo}, {hi}] rad/s "
                          f"(got {sched!r})")


def _read(name: str) -> str:
    return resources.files("exo_hri_bench.tasks").joinpath("indego", name).read_text()


def parse_task(text: str, source: str = "<string>", read=_read) -> TaskSpec:
    """Parse and validate one task file; every error names ``source`` and the field."""
    def fail(msg: str) -> ConfigError:
        return ConfigError(msg if msg.startswith(source) else f"{source}: {msg}")

    data = load_json(text, source)
    if not isinstance(data, Mapping):
        raise fail(f"expected a JSON object (got {type(data).__name__})")
    d = dict(data)
    try:
        if "user" in d:
            d["user"] = UserProfile.from_dict(d["user"], source=f"{source} user")
        if "users" in d:
            d["users"] = UserDistribution.from_dict(d["users"], source=f"{source} users")
        if "random_schedule" in d:
            d["random_schedule"] = from_dict(RandomSchedule, d["random_schedule"], source=f"{source} random_schedule")
        for key in ("train_schedule", "test_schedule"):
            if key in d:
                if not isinstance(d[key], list):
                    raise fail(f"field {key!r} must be a list")
                d[key] = tuple(d[key])
        if "heldout_users" in d:
            raise fail("held-out users belong in 'heldout_file', not inline")
        if d.get("heldout_file"):
            if not isinstance(d["heldout_file"], str) or not _SAFE_NAME.fullmatch(d["heldout_file"]):
                raise fail(f"field 'heldout_file' must be a file name in tasks/indego/ (got {d['heldout_file']!r})")
            d["heldout_users"] = load_heldout(d["heldout_file"], read)
        return from_dict(TaskSpec, d, source=source)
    except ConfigError as exc:
        raise fail(str(exc)) from exc


def load_heldout(name: str, read=_read) -> tuple[UserProfile, ...]:
    """A versioned file of held-out users: ``{"version": N, "users": [profile, ...]}``."""
    src = f"tasks/indego/{name}"
    try:
        text = read(name)
    except (OSError, UnicodeDecodeError) as exc:  # missing, a directory, unreadable, not text
        raise ConfigError(f"{src}: held-out user file cannot be read ({type(exc).__name__}: {exc})") from exc
    data = load_json(text, src)
    if not isinstance(data, Mapping) or not isinstance(data.get("users"), list) or not data["users"]:
        raise ConfigError(f"{src}: needs a non-empty list 'users'")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or not 0 <= version <= 10**6:
        raise ConfigError(f"{src}: field 'version' must be a whole number in [0, 1000000] (got {version!r})")
    if len(data["users"]) > MAX_HELDOUT_USERS:
        raise ConfigError(f"{src}: at most {MAX_HELDOUT_USERS} held-out users (got {len(data['users'])})")
    return tuple(UserProfile.from_dict(u, source=f"{src} users[{i}]") for i, u in enumerate(data["users"]))


#: Most held-out users a file may list (each is evaluated, and a physics model is built for each).
MAX_HELDOUT_USERS = 1000
#: A held-out file is named, never a path: it lives beside the task file.
_SAFE_NAME = re.compile(r"[A-Za-z0-9_.-]{1,128}\.json")


def task_file_digest(name: str, spec: TaskSpec | None = None) -> str:
    """SHA-256 (16 hex) of a task's file and its held-out users file: any edit changes it. ``spec`` is
    the loaded task, when the caller has it."""
    import hashlib

    spec = spec or load_task(name)
    text = _read(TASK_FILES[name]) + (_read(spec.heldout_file) if spec.heldout_file else "")
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_task(name: str) -> TaskSpec:
    """Load ``tasks/indego/<name>.json``."""
    if name not in TASK_FILES:
        raise ConfigError(f"unknown task {name!r}; valid: {sorted(TASK_FILES)}")
    return parse_task(_read(TASK_FILES[name]), source=f"tasks/indego/{TASK_FILES[name]}")
