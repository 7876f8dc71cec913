"""Oracle: reads the hidden desired frequency and sets the E_eff whose iCPG steady state it is.

**Privileged** — it sees ``info["omega_desired"]``, which no real controller can: an upper bound for
the frequency-tracking metrics, never a method. Leaderboards mark its rows.
"""

from __future__ import annotations

import numpy as np

from baselines.base import BaseAgent


class OracleAgent(BaseAgent):
    name = "oracle"
    privileged = True

    def train(self, env_factory, budget_steps: int = 0, seed: int = 0) -> None:
        from baselines.base import ActionMap

        env = env_factory()
        self.actions = ActionMap(env)
        icpg = env.unwrapped.task.loop_config.icpg if hasattr(env.unwrapped, "task") else env.unwrapped.icpg_params
        self.state = {"omega_ss": icpg.omega_ss, "psi_omega": icpg.psi_omega}
        env.close()

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        amap = self._require_bound()
        e = (float(info["omega_desired"]) - self.state["omega_ss"]) / self.state["psi_omega"]
        if amap.mode == "energy":
            return amap.for_energy(e)
        energy = float(obs[0])
        return amap.for_gain(max(e / energy, 1e-9) if abs(energy) > 1e-6 else 1.0, energy)
