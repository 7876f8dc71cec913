"""Fixed-gain baselines: E_eff = k·E with one gain k tuned on training users only.

The gain is chosen from a log-spaced grid on the training split, never on test metrics, by one of two
objectives: ``fixed_gain`` by the mean episode return of the env's own reward (the signal every
learning agent optimizes; the paper's baseline), ``fixed_gain_score`` by the leaderboard's score (a
yardstick: the best a single gain does, whatever the reward says). With a step budget the grid is
thinned to what the budget affords (at least one episode per gain).
"""

from __future__ import annotations

import numpy as np

from baselines.base import OBJECTIVES, ActionMap, BaseAgent, budgeted_grid, grid_search

DEFAULT_GAINS = tuple(float(g) for g in np.geomspace(0.05, 100.0, 23))


class FixedGainAgent(BaseAgent):
    name = "fixed_gain"
    default_objective = "return"

    def __init__(self, gain: float = 1.0, episodes_per_gain: int = 2, objective: str | None = None,
                 **config) -> None:
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"FixedGainAgent.gain must be > 0 (got {gain!r})")
        objective = objective or self.default_objective
        if objective not in OBJECTIVES:
            raise ValueError(f"FixedGainAgent.objective must be one of {OBJECTIVES} (got {objective!r})")
        super().__init__(gain=float(gain), episodes_per_gain=int(episodes_per_gain), objective=objective, **config)
        self.state = {"gain": float(gain), "tuning": {}}

    @property
    def gain(self) -> float:
        return float(self.state["gain"])

    @property
    def tuning(self) -> dict[float, float]:
        """Each gain tried and its mean objective on the training episodes."""
        return {float(k): v for k, v in self.state["tuning"].items()}

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        return self._require_bound().for_gain(self.gain, float(obs[0]))

    def act_on(self, env):
        """The policy for ``env`` as a function of the observation (for the paper reproduction)."""
        amap = ActionMap.of(env)
        return lambda obs: amap.for_gain(self.gain, float(obs[0]))

    def train(self, env_factory, budget_steps: int | None = None, seed: int = 0,
              gains: tuple[float, ...] = DEFAULT_GAINS, episodes: int | None = None) -> FixedGainAgent:
        self.bind(env_factory)
        env = env_factory()
        gains, per_gain = budgeted_grid(gains, episodes or self.config["episodes_per_gain"], budget_steps,
                                        getattr(env.unwrapped, "max_episode_steps", 300))
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(per_gain)]
        amap = self.actions
        best, tuning = grid_search(env, gains, lambda g: lambda obs, info: amap.for_gain(g, float(obs[0])), seeds,
                                   self.config["objective"])
        env.close()
        self.state = {"gain": best, "tuning": tuning}
        return self


class ScoreTunedFixedGainAgent(FixedGainAgent):
    """:class:`FixedGainAgent` whose gain maximizes the leaderboard's score on the training users."""

    name = "fixed_gain_score"
    default_objective = "score"
