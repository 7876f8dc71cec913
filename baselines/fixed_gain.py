"""Fixed-gain baseline: E_eff = k·E with one gain k tuned on training users only.

The gain is chosen from a log-spaced grid by the mean episode return of the env's own reward on the
training split (the signal every learning agent optimizes), never by test metrics. With a step budget
the grid is thinned to what the budget affords (at least one episode per gain).
"""

from __future__ import annotations

import numpy as np

from baselines.base import ActionMap, BaseAgent, run_episode

DEFAULT_GAINS = tuple(float(g) for g in np.geomspace(0.05, 100.0, 23))


class FixedGainAgent(BaseAgent):
    name = "fixed_gain"

    def __init__(self, gain: float = 1.0, episodes_per_gain: int = 2, **config) -> None:
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"FixedGainAgent.gain must be > 0 (got {gain!r})")
        super().__init__(gain=float(gain), episodes_per_gain=int(episodes_per_gain), **config)
        self.state = {"gain": float(gain), "tuning": {}}

    @property
    def gain(self) -> float:
        return float(self.state["gain"])

    @property
    def tuning(self) -> dict[float, float]:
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
        per_gain = episodes or self.config["episodes_per_gain"]
        if budget_steps is not None:
            horizon = getattr(env.unwrapped, "max_episode_steps", 300)
            affordable = max(1, budget_steps // horizon)
            per_gain = max(1, min(per_gain, affordable // 3))
            n = max(3, min(len(gains), affordable // per_gain))
            gains = tuple(float(g) for g in np.geomspace(min(gains), max(gains), n))
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(per_gain)]
        best = (-np.inf, self.gain)
        tuning = {}
        for g in gains:
            self.state["gain"] = g
            ret = np.mean([run_episode(env, self.act, s)[0] for s in seeds])
            tuning[f"{g:.6g}"] = float(ret)
            best = max(best, (float(ret), g))
        env.close()
        self.state = {"gain": best[1], "tuning": tuning}
        return self
