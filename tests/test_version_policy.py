"""The version policy (docs/tasks.md): an id's version is its task file's; an older version of a name
raises Gymnasium's deprecation error naming the current one; a frozen id states its numbers."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import pytest

import exo_hri_bench  # noqa: F401  (registers the ids)
from exo_hri_bench.envs import registration as reg
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.specs import TASK_FILES, file_version
from exo_hri_bench.specs.scenarios import load_paper_scenario
from exo_hri_bench.specs.taskspec import load_task


@pytest.mark.parametrize("task", sorted(TASK_FILES))
def test_a_physics_id_is_its_task_files_version(task):
    name, v = reg.PHYSICS_IDS[task]
    assert v == load_task(task).version == file_version("indego", TASK_FILES[task])
    assert reg.INDEGO_IDS[task] == f"ExoHRI/Indego-{name}-v{v}" in gym.registry
    assert reg.INDEGO_TEST_IDS[task] == f"ExoHRI/Indego-{name}-Test-v{v}" in gym.registry


@pytest.mark.parametrize("name", sorted(reg.PAPER_IDS))
def test_a_paper_id_is_its_scenario_files_version(name):
    scenario, v = reg.PAPER_IDS[name]
    assert v == load_paper_scenario(scenario).version and f"ExoHRI/{name}-v{v}" in gym.registry


@pytest.mark.parametrize("task", [t for t in sorted(TASK_FILES) if reg.PHYSICS_IDS[t][1] > 0])
def test_an_older_version_raises_a_deprecation_naming_the_current(task):
    name, v = reg.PHYSICS_IDS[task]
    with pytest.raises(gym.error.DeprecatedEnv, match=f"Indego-{name}-v{v}"):
        gym.make(f"ExoHRI/Indego-{name}-v{v - 1}")


def test_every_registered_id_follows_the_policy_or_is_frozen():
    current = {f"ExoHRI/{n}-v{v}" for n, (_, v) in reg.PAPER_IDS.items()} | set(reg.INDEGO_IDS.values()) \
        | set(reg.INDEGO_TEST_IDS.values())
    ours = {i for i in gym.registry if i.startswith("ExoHRI/")}
    assert ours == current | set(reg.FROZEN_IDS)


def test_the_frozen_id_states_its_numbers():
    """PaperWeak-v0's reward is written out, not the defaults of the day: the same object whatever
    RewardConfig's defaults are (here they agree; a change to them leaves v0 as it is)."""
    import ast

    tree = ast.parse(open(reg.__file__).read())
    call = next(n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                and any(getattr(t, "id", None) == "PAPER_V0_REWARD" for t in n.targets))
    stated = {k.arg: ast.literal_eval(k.value) for k in call.keywords}  # literals only: no default leaks in
    assert stated == dataclasses.asdict(reg.PAPER_V0_REWARD)
    assert set(stated) == {f.name for f in dataclasses.fields(RewardConfig)}, "every field stated"
