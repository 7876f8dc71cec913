"""Gymnasium ids, registered by string entry point so nothing heavy is imported until used."""

from __future__ import annotations

import gymnasium as gym

from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.specs import TASK_FILES, file_version

#: ``ExoHRI/PaperWeak-v0`` is frozen: the weak scenario under eq. (11)-(13) alone, with these numbers
#: (the package defaults when it was made), whatever the defaults become.
PAPER_V0_REWARD = RewardConfig(
    k_energy=1e-05, k_omega=1.0, k_omega_ddot=0.01, safety_penalty=5.0, jump_penalty=2.0, jump_threshold_j=0.01,
    jump_delay_s=0.05, jump_delay_cycles=0.0, jump_detector="absolute", omega_min=1.0, omega_max=2.6,
    rho_min=29.324379357041096, rho_max=40.32102161593151, k_follow=0.0, kind="icpg", k_tracking=1.0)

#: The physics tasks' id names. An id's version is its task file's ``version`` (docs/tasks.md: the
#: version policy); every earlier version of a name raises Gymnasium's deprecation error naming the
#: current one.
PHYSICS_NAMES: dict[str, str] = {
    "population": "Population",
    "cohort": "Cohort",
    "weak_muscle": "WeakMuscle",
    "strong_muscle": "StrongMuscle",
    "changing_intent": "ChangingIntent",
    "fatigue": "Fatigue",
}
#: Task name -> (id name, version from the task file).
PHYSICS_IDS: dict[str, tuple[str, int]] = {task: (name, file_version("indego", TASK_FILES[task]))
                                           for task, name in PHYSICS_NAMES.items()}
#: The reduced env's scenarios: id name -> (scenario, version from tasks/paper/<scenario>.json).
PAPER_IDS: dict[str, tuple[str, int]] = {name: (scenario, file_version("paper", f"{scenario}.json"))
                                         for name, scenario in (("PaperWeak", "weak"), ("PaperStrong", "strong"))}

_INDEGO = "exo_hri_bench.envs.indego:IndegoEnv"
_PAPER = "exo_hri_bench.envs.paper:PaperEnv"
#: id -> (entry point, default kwargs). Each physics task has two ids: ``ExoHRI/Indego-<Task>-vN``
#: (the training split) and ``ExoHRI/Indego-<Task>-Test-vN`` (the evaluation split: held-out users
#: and the test stream of schedules), so a script that takes only an id can train on one and
#: evaluate on the other.
ENV_IDS: dict[str, tuple[str, dict]] = {
    **{f"ExoHRI/{name}-v{v}": (_PAPER, {"scenario": scenario}) for name, (scenario, v) in PAPER_IDS.items()},
    # frozen: kept beside PaperWeak's current version, with its reward stated above
    "ExoHRI/PaperWeak-v0": (_PAPER, {"scenario": "weak", "reward": PAPER_V0_REWARD}),
    **{f"ExoHRI/Indego-{name}-v{v}": (_INDEGO, {"task": task}) for task, (name, v) in PHYSICS_IDS.items()},
    **{f"ExoHRI/Indego-{name}-Test-v{v}": (_INDEGO, {"task": task, "split": "test"})
       for task, (name, v) in PHYSICS_IDS.items()},
}
#: Ids kept at an older version than their file's, with their numbers frozen in this module.
FROZEN_IDS = ("ExoHRI/PaperWeak-v0",)
#: The physics ids of the training split (dm_control task name -> Gymnasium id), and of the test split.
INDEGO_IDS: dict[str, str] = {task: f"ExoHRI/Indego-{name}-v{v}" for task, (name, v) in PHYSICS_IDS.items()}
INDEGO_TEST_IDS: dict[str, str] = {task: f"ExoHRI/Indego-{name}-Test-v{v}" for task, (name, v) in PHYSICS_IDS.items()}


def register_envs() -> None:
    """Register every exo-hri-bench id with Gymnasium (idempotent)."""
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
