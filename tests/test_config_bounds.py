"""Every task-file field is bounded physically (issue 31): a strength near zero (which ran until the
physics diverged), a group's effective strength, and the held-out users file's version."""

from __future__ import annotations

import json

import pytest

from exo_hri_bench.model.anthropometry import GroupStrength, UserConfig
from exo_hri_bench.specs.taskspec import _read, load_heldout, parse_task
from exo_hri_bench.validation import ConfigError


@pytest.mark.parametrize("strength", [1e-300, 1e-6, 0.004, 3.5])
def test_a_task_file_strength_outside_the_physical_range_is_refused(strength):
    d = json.loads(_read("weak_muscle.json"))
    d["user"]["body"]["strength"] = strength
    with pytest.raises(ConfigError, match="strength must lie in"):
        parse_task(json.dumps(d), source="t.json")


def test_a_groups_effective_strength_is_bounded_too():
    with pytest.raises(ConfigError, match="effective strength"):
        UserConfig(strength=0.01, groups=GroupStrength(knee_extensors=0.1))
    assert UserConfig(strength=0.01, groups=GroupStrength(knee_extensors=0.5)).muscle_strength("knee_extensors") \
        == pytest.approx(0.005)


@pytest.mark.parametrize("version", ["abc", -1, 1e300, True, 2.5, None])
def test_the_heldout_files_version_must_be_a_whole_number(version):
    data = json.loads(_read("cohort_heldout_v0.json"))
    data["version"] = version
    with pytest.raises(ConfigError, match="'version' must be a whole number"):
        load_heldout("h.json", read=lambda name: json.dumps(data))
