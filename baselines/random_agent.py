"""Random baseline: uniform actions in [-1, 1] from the agent's own seeded generator."""

from __future__ import annotations

import numpy as np

from baselines.base import BaseAgent


class RandomAgent(BaseAgent):
    name = "random"
    #: It reads no observation (the board's bound on such policies applies to it).
    reads_observation = False

    def train(self, env_factory, budget_steps: int = 0, seed: int = 0) -> None:
        self.bind(env_factory)
        self.state = {"seed": int(seed)}
        self._rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        self._require_bound()
        if not hasattr(self, "_rng"):
            self._rng = np.random.default_rng(self.state.get("seed", 0))
        return self._rng.uniform(-1.0, 1.0, 1).astype(np.float32)
