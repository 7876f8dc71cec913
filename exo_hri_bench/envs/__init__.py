"""Gymnasium environments. Importing this package registers the ids (nothing heavy is imported)."""

from exo_hri_bench.envs.registration import ENV_IDS, register_envs

__all__ = ["ENV_IDS", "register_envs"]
