"""ACPG baseline: no learning, the effective energy is the user's own, E_eff = E (paper's control case)."""

from __future__ import annotations

import numpy as np


class ACPGAgent:
    """E_eff = E. Works with any env exposing ``action_for_energy`` (energy mode) or gain mode."""

    name = "acpg"

    def __init__(self, env) -> None:
        self._env = env.unwrapped

    def act(self, obs: np.ndarray) -> np.ndarray:
        if getattr(self._env, "action_mode", "energy") == "gain":
            return np.zeros(1, dtype=np.float32)  # gain = gain_max ** 0 = 1
        return self._env.action_for_energy(float(obs[0]))
