"""User profiles, cohort distributions, task files and the redundancy solver."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from exo_hri_bench.specs.taskspec import TASK_FILES, RandomSchedule, load_heldout, load_task, parse_task
from exo_hri_bench.user.profile import UserDistribution, UserProfile
from exo_hri_bench.validation import ConfigError


def test_bounded_least_squares_matches_scipy_bvls():
    """The compiled loop's active set (its Python statement, tests/oracle/redundancy.py) finds scipy's
    optimum, cold and warm-started."""
    from oracle.redundancy import bounded_least_squares

    rng = np.random.default_rng(0)
    hit_top = 0
    warm = [0] * 9  # one warm-started sequence through all problems: the start never changes the optimum
    for _ in range(200):
        A = rng.normal(size=(3, 9)) * rng.uniform(10, 300)
        b = rng.normal(size=3) * rng.uniform(1, 400)
        reg = 1e-2 * np.max(np.abs(A)) ** 2
        u = bounded_least_squares(A, b, reg)
        aug = np.vstack([A, np.sqrt(reg) * np.eye(9)])
        ref = lsq_linear(aug, np.concatenate([b, np.zeros(9)]), bounds=(0, 1), method="bvls").x
        np.testing.assert_allclose(u, ref, atol=1e-9)
        np.testing.assert_allclose(bounded_least_squares(A, b, reg, warm=warm), ref, atol=1e-9)
        hit_top += np.any(u >= 1 - 1e-12)
    assert hit_top > 10  # the upper bound was exercised, not only nnls


def test_profile_validation_names_the_field():
    with pytest.raises(ConfigError, match="band_rad_s"):
        UserProfile(band_rad_s=0.0)
    with pytest.raises(ConfigError, match="pulse_duration_s"):
        UserProfile(pulse_period_s=0.2, pulse_duration_s=0.3)
    with pytest.raises(ConfigError, match="unknown field"):
        UserProfile.from_dict({"strenght": 1.0})
    with pytest.raises(ConfigError, match="strength"):
        UserProfile.from_dict({"body": {"strength": -1.0}})
    p = UserProfile.from_dict({"body": {"strength": 0.3}, "fatigue": {"fatigue_rate": 0.05}})
    assert UserProfile.from_dict(p.to_dict()) == p


def test_cohort_sampling_is_reproducible_and_inside_its_support():
    spec = load_task("cohort")
    a = [spec.users.sample(np.random.default_rng(4)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(1)
    users = [spec.users.sample(rng) for _ in range(200)]
    assert len(set(users)) == 200
    h = np.array([u.body.height_m for u in users])
    s = np.array([u.body.strength for u in users])
    assert h.min() >= 1.56 and h.max() <= 1.9 and 0.08 <= s.min() and s.max() <= 2.0
    assert abs(np.median(s) - 0.5) < 0.1  # lognormal median
    assert {u.body.sex for u in users} == {"male", "female"}
    with pytest.raises(ConfigError, match="unknown field"):
        UserDistribution.from_dict({"heigth_m": 1.7})
    with pytest.raises(ConfigError, match="exactly one of"):
        UserDistribution.from_dict({"height_m": {"gauss": [1.7, 0.1]}})
    with pytest.raises(ConfigError, match="unknown muscle group"):
        UserDistribution.from_dict({"groups": {"biceps": 1.0}})


def test_every_task_file_loads_and_heldout_users_are_versioned_and_distinct():
    for name in TASK_FILES:
        spec = load_task(name)
        assert spec.name == name and spec.version >= 0 and spec.duration_s > 0
    cohort = load_task("cohort")
    assert len(cohort.heldout_users) == 8 and len(set(cohort.heldout_users)) == 8
    rng = np.random.default_rng(0)
    assert cohort.episode_user("test", rng, index=3) == cohort.heldout_users[3]
    train = {cohort.episode_user("train", rng) for _ in range(20)}
    assert not train & set(cohort.heldout_users)
    assert load_task("fatigue").user.fatigue is not None


def test_random_schedules_respect_their_rules():
    rs = RandomSchedule(n_segments=20, low=1.6, high=2.3, min_change=0.15)
    for seed in range(3):
        sched = rs.draw(np.random.default_rng(seed), start=1.5)
        w = np.array((1.5,) + sched)
        assert np.all(np.abs(np.diff(w)) >= 0.15 - 1e-4) and w[1:].min() >= 1.6 and w[1:].max() <= 2.3
    with pytest.raises(ConfigError, match="min_change"):
        RandomSchedule(low=1.6, high=1.7, min_change=0.2)


def _weak() -> dict:
    return json.loads(load_task.__globals__["_read"]("weak_muscle.json"))


@pytest.mark.parametrize("patch, field", [
    ({"segment_s": -1}, "segment_s"),
    ({"train_schedule": [2.0, 9.0, 2.0]}, "train_schedule"),
    ({"user": {"band_rad_s": -0.1}}, "band_rad_s"),
    ({"reward": {"k_omeg": 1.0}}, "k_omeg"),
    ({"colour": "red"}, "colour"),
])
def test_invalid_task_files_name_file_and_field(patch, field):
    d = _weak()
    d.update(patch)
    with pytest.raises(ConfigError) as err:
        parse_task(json.dumps(d), source="tasks/indego/bad.json")
    assert "tasks/indego/bad.json" in str(err.value) and field in str(err.value)
    with pytest.raises(ConfigError, match="bad.json.*not valid JSON"):
        parse_task("{", source="tasks/indego/bad.json")


def test_a_corrupt_heldout_file_is_refused_by_name():
    with pytest.raises(ConfigError, match="users.json.*non-empty list"):
        load_heldout("users.json", read=lambda _: '{"version": 0, "users": []}')
    with pytest.raises(ConfigError, match=r"users\[0\]"):
        load_heldout("users.json", read=lambda _: '{"version": 0, "users": [{"effort_nm": -3}]}')


def test_the_test_split_draws_its_own_random_schedules():
    """A seed gives the training split the schedule it always had, and the test split another one,
    also reproducible: changing_intent's one user would otherwise meet the training schedules when
    evaluated."""
    spec = load_task("changing_intent")
    train = [spec.schedule("train", np.random.default_rng(s), 1.5) for s in range(5)]
    test = [spec.schedule("test", np.random.default_rng(s), 1.5) for s in range(5)]
    assert train == [spec.random_schedule.draw(np.random.default_rng(s), 1.5) for s in range(5)]
    assert all(a != b for a, b in zip(train, test, strict=True)) and len(set(test)) == 5
    assert test == [spec.schedule("test", np.random.default_rng(s), 1.5) for s in range(5)]
