"""ACPG baseline: no learning, the effective energy is the user's own, E_eff = E (the paper's control case)."""

from __future__ import annotations

import numpy as np

from baselines.base import ActionMap, BaseAgent


class ACPGAgent(BaseAgent):
    """E_eff = E, in the env's action mode (gain mode: a = 0; energy mode: a = E / E_eff,max)."""

    name = "acpg"

    def __init__(self, env=None, **config) -> None:
        super().__init__(**config)
        if env is not None:  # bound to the caller's env directly (not closed, unlike bind())
            self.actions = ActionMap.of(env)

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        return self._require_bound().for_gain(1.0, float(obs[0]))
