"""Template agent: copy this file to submit a personalization algorithm to the leaderboard.

It runs unmodified (``exo-hri-bench leaderboard --agents template,...``). The example policy is an
*energy-momentum amplifier*: E_eff = E + k·(E − E_avg), which amplifies recent pushes (weak users)
without amplifying the user's accumulated energy; ``k`` is picked on the training split from a few
values by the env's reward, within the step budget. Replace ``train`` and ``act`` with your method.

Rules of the benchmark: use only ``obs`` (and never hidden state in ``info``, unless you set
``privileged = True``, which marks your row as an upper bound); respect ``budget_steps``; draw all
randomness from ``seed``; return float32 actions of shape (1,) in [-1, 1].
"""

from __future__ import annotations

import numpy as np

from baselines.base import BaseAgent
from exo_hri_bench.control.runner import run_episode


class TemplateAgent(BaseAgent):
    name = "template"
    privileged = False

    def __init__(self, candidates: tuple[float, ...] = (0.0, 2.0, 8.0), **config) -> None:
        super().__init__(candidates=list(candidates), **config)
        self.state = {"k": 0.0, "returns": {}}

    def train(self, env_factory, budget_steps: int, seed: int) -> None:
        self.bind(env_factory)  # reads the env's action semantics (energy or gain mode)
        env = env_factory()
        horizon = getattr(env.unwrapped, "max_episode_steps", 300)
        tries = self.config["candidates"][: max(1, budget_steps // horizon)]
        rng = np.random.default_rng(seed)
        returns = {}
        for k in tries:
            self.state["k"] = float(k)
            returns[str(k)] = run_episode(env, self.act, int(rng.integers(2**31))).total_reward
        env.close()
        self.state = {"k": float(max(tries, key=lambda k: returns[str(k)])), "returns": returns}

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        energy, energy_avg = float(obs[0]), float(obs[1])
        e_eff = energy + self.state["k"] * (energy - energy_avg)
        return self._require_bound().for_effective_energy(e_eff, energy)
