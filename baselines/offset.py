"""The offset probe: E_eff = E + c, one offset c for every wearer, tuned by the score on the
training split — the ACPG shifted, which reads the user's energy but adapts nothing to who they
are. A ranked row must clear it to show that it personalizes.

The offset comes from a grid over [``low_j``, ``high_j``] (0, the ACPG, included), thinned to what
the step budget affords, each candidate scored on the same training episodes.
"""

from __future__ import annotations

import numpy as np

from baselines.base import BaseAgent, budgeted_grid, grid_search

#: The default grid of offsets (J): the steady states they add to the ACPG's span the schedules'
#: range (ψ_ω · 150 J ≈ 1.1 rad/s).
DEFAULT_OFFSETS_J = tuple(float(c) for c in np.linspace(-75.0, 150.0, 19))


class OffsetAgent(BaseAgent):
    name = "offset"

    def __init__(self, offset_j: float = 0.0, episodes_per_offset: int = 2, **config) -> None:
        if not np.isfinite(offset_j):
            raise ValueError(f"OffsetAgent.offset_j must be finite (got {offset_j!r})")
        super().__init__(offset_j=float(offset_j), episodes_per_offset=int(episodes_per_offset), **config)
        self.state = {"offset_j": float(offset_j), "tuning": {}}

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        return self._require_bound().for_energy(float(obs[0]) + float(self.state["offset_j"]))

    def train(self, env_factory, budget_steps: int | None = None, seed: int = 0) -> OffsetAgent:
        self.bind(env_factory)
        env = env_factory()
        offsets, per = budgeted_grid(DEFAULT_OFFSETS_J, self.config["episodes_per_offset"], budget_steps,
                                     getattr(env.unwrapped, "max_episode_steps", 300), spacing="linear")
        offsets = tuple(sorted(set(offsets) | {0.0}))
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(per)]
        amap = self.actions
        best, tuning = grid_search(env, offsets, lambda c: lambda obs, info: amap.for_energy(float(obs[0]) + c),
                                   seeds, "score")
        env.close()
        self.state = {"offset_j": best, "tuning": tuning}
        return self
