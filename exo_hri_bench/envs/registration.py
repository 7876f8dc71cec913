"""Gymnasium ids, registered by string entry point so nothing heavy is imported until used."""

from __future__ import annotations

import gymnasium as gym

from exo_hri_bench.icpg.rewards import RewardConfig

#: The reward the reduced scenarios had at v0: the package defaults, eq. (11)-(13) without R_F.
PAPER_V0_REWARD = RewardConfig()

#: id -> (entry point, default kwargs)
ENV_IDS: dict[str, tuple[str, dict]] = {
    "ExoHRI/PaperWeak-v1": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "weak"}),
    # v0: the weak scenario under eq. (11)-(13) alone (weak v1 added interaction following, R_F)
    "ExoHRI/PaperWeak-v0": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "weak", "reward": PAPER_V0_REWARD}),
    "ExoHRI/PaperStrong-v0": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "strong"}),
    "ExoHRI/Indego-WeakMuscle-v2": ("exo_hri_bench.envs.indego:IndegoEnv", {"task": "weak_muscle"}),
    "ExoHRI/Indego-StrongMuscle-v2": ("exo_hri_bench.envs.indego:IndegoEnv", {"task": "strong_muscle"}),
    "ExoHRI/Indego-ChangingIntent-v2": ("exo_hri_bench.envs.indego:IndegoEnv", {"task": "changing_intent"}),
    "ExoHRI/Indego-Fatigue-v1": ("exo_hri_bench.envs.indego:IndegoEnv", {"task": "fatigue"}),
    "ExoHRI/Indego-Cohort-v2": ("exo_hri_bench.envs.indego:IndegoEnv", {"task": "cohort"}),
}
#: The physics ids (dm_control task name -> Gymnasium id).
INDEGO_IDS: dict[str, str] = {kw["task"]: env_id for env_id, (ep, kw) in ENV_IDS.items() if "indego" in ep}


def register_envs() -> None:
    """Register every exo-hri-bench id with Gymnasium (idempotent)."""
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
