"""Gymnasium ids, registered by string entry point so nothing heavy is imported until used."""

from __future__ import annotations

import gymnasium as gym

#: id -> (entry point, default kwargs)
ENV_IDS: dict[str, tuple[str, dict]] = {
    "ExoHRI/PaperWeak-v0": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "weak"}),
    "ExoHRI/PaperStrong-v0": ("exo_hri_bench.envs.paper:PaperEnv", {"scenario": "strong"}),
}


def register_envs() -> None:
    """Register every exo-hri-bench id with Gymnasium (idempotent)."""
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=False)
