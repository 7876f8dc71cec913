"""Gymnasium ids, registered by string entry point so nothing heavy is imported until used."""

from __future__ import annotations

import gymnasium as gym

from exo_hri_bench.icpg.rewards import RewardConfig

#: The reward the reduced scenarios had at v0: the package defaults, eq. (11)-(13) without R_F.
PAPER_V0_REWARD = RewardConfig()

#: The physics tasks' id names and versions. A version counts changes to what an id means (the task
#: file, the reward, the score); every earlier version raises Gymnasium's deprecation error naming
#: this one. v3 / Fatigue v2 / Population v0: score version 2 (docs/scoring.md); Cohort v3 also
#: draws change times and bands per episode over a wider frequency range.
PHYSICS_IDS: dict[str, tuple[str, int]] = {
    "population": ("Population", 0),
    "cohort": ("Cohort", 3),
    "weak_muscle": ("WeakMuscle", 3),
    "strong_muscle": ("StrongMuscle", 3),
    "changing_intent": ("ChangingIntent", 3),
    "fatigue": ("Fatigue", 2),
}

_INDEGO = "exo_hri_bench.envs.indego:IndegoEnv"
#: id -> (entry point, default kwargs). Each physics task has two ids: ``ExoHRI/Indego-<Task>-vN``
#: (the training split) and ``ExoHRI/Indego-<Task>-Test-vN`` (the evaluation split: held-out users
#: and the test stream of schedules), so a script that takes only an id can train on one and
#: evaluate on the other.
ENV_IDS: dict[str, tuple[str, dict]] = {
    "ExoHRI/PaperWeak-v1": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "weak"}),
    # v0: the weak scenario under eq. (11)-(13) alone (weak v1 added interaction following, R_F)
    "ExoHRI/PaperWeak-v0": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "weak", "reward": PAPER_V0_REWARD}),
    "ExoHRI/PaperStrong-v0": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "strong"}),
    **{f"ExoHRI/Indego-{name}-v{v}": (_INDEGO, {"task": task}) for task, (name, v) in PHYSICS_IDS.items()},
    **{f"ExoHRI/Indego-{name}-Test-v{v}": (_INDEGO, {"task": task, "split": "test"})
       for task, (name, v) in PHYSICS_IDS.items()},
}
#: The physics ids of the training split (dm_control task name -> Gymnasium id), and of the test split.
INDEGO_IDS: dict[str, str] = {task: f"ExoHRI/Indego-{name}-v{v}" for task, (name, v) in PHYSICS_IDS.items()}
INDEGO_TEST_IDS: dict[str, str] = {task: f"ExoHRI/Indego-{name}-Test-v{v}" for task, (name, v) in PHYSICS_IDS.items()}


def register_envs() -> None:
    """Register every exo-hri-bench id with Gymnasium (idempotent)."""
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
