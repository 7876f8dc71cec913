"""Fixed-gain baseline: E_eff = k·E with one gain k tuned on training users only.

The gain is chosen from a log-spaced grid by the mean episode return of the env's own reward on the
training schedule (the signal every learning agent optimizes), never by test metrics.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

DEFAULT_GAINS = tuple(float(g) for g in np.geomspace(0.05, 100.0, 23))


class FixedGainAgent:
    name = "fixed_gain"

    def __init__(self, gain: float = 1.0) -> None:
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"FixedGainAgent.gain must be > 0 (got {gain!r})")
        self.gain = float(gain)
        self.tuning: dict[float, float] = {}

    def act_on(self, env) -> Callable[[np.ndarray], np.ndarray]:
        """The policy for ``env`` (energy or gain action mode)."""
        base = env.unwrapped
        if getattr(base, "action_mode", "energy") == "gain":
            a = np.array([np.clip(np.log(self.gain) / np.log(base.gain_max), -1, 1)], np.float32)
            return lambda obs: a
        return lambda obs: base.action_for_energy(self.gain * float(obs[0]))

    def train(self, env_factory: Callable[[], object], episodes: int = 2, seed: int = 0,
              gains: tuple[float, ...] = DEFAULT_GAINS) -> FixedGainAgent:
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(episodes)]
        best = (-np.inf, self.gain)
        for g in gains:
            self.gain = g
            env = env_factory()
            act = self.act_on(env)
            total = 0.0
            for s in seeds:
                obs, _ = env.reset(seed=s)
                done = False
                while not done:
                    obs, r, term, trunc, _ = env.step(act(obs))
                    total += r
                    done = term or trunc
            self.tuning[g] = total / len(seeds)
            best = max(best, (self.tuning[g], g))
        self.gain = best[1]
        return self
