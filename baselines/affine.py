"""The affine probe: E_eff = k·E + c, one gain and one offset for every wearer, tuned by the score on
the training split — the offset and fixed-gain probes together, and the strongest fixed rule of the
paper's observation on the board.

Its tuning does not depend on the cell's budget: it always scores every pair of its grid (4 gains ×
5 offsets) on the same ``episodes_per_pair`` training episodes (2 by default, 40 episodes in all), so
the bar it sets stays as high when the learners train on little as when they train on much.
"""

from __future__ import annotations

import itertools

import numpy as np

from baselines.base import BaseAgent, grid_search

GAINS = (0.3, 0.5, 1.0, 2.0)
OFFSETS_J = (0.0, 15.0, 30.0, 60.0, 100.0)


class AffineAgent(BaseAgent):
    name = "affine"

    def __init__(self, gain: float = 1.0, offset_j: float = 0.0, episodes_per_pair: int = 2, **config) -> None:
        if not (np.isfinite(gain) and gain > 0 and np.isfinite(offset_j)):
            raise ValueError(f"AffineAgent needs a gain > 0 and a finite offset (got {gain!r}, {offset_j!r})")
        if not (isinstance(episodes_per_pair, int) and episodes_per_pair >= 1):
            raise ValueError(f"AffineAgent.episodes_per_pair must be an int >= 1 (got {episodes_per_pair!r})")
        super().__init__(gain=float(gain), offset_j=float(offset_j), episodes_per_pair=episodes_per_pair, **config)
        self.state = {"gain": float(gain), "offset_j": float(offset_j), "tuning": {}}

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        return self._require_bound().for_energy(self.state["gain"] * float(obs[0]) + self.state["offset_j"])

    def train(self, env_factory, budget_steps: int | None = None, seed: int = 0) -> AffineAgent:
        self.bind(env_factory)
        env = env_factory()
        pairs = list(itertools.product(GAINS, OFFSETS_J))
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(self.config["episodes_per_pair"])]
        amap = self.actions
        def policy(i):
            k, c = pairs[i]
            return lambda obs, info: amap.for_energy(k * float(obs[0]) + c)

        best, tuning = grid_search(env, list(range(len(pairs))), policy, seeds, "score")
        env.close()
        k, c = pairs[int(best)]
        self.state = {"gain": k, "offset_j": c,
                      "tuning": {f"{pairs[int(i)][0]:g}E{pairs[int(i)][1]:+g}J": v for i, v in tuning.items()}}
        return self
