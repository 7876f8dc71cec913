"""Oracle: reads the hidden desired frequency and sets the E_eff whose iCPG steady state it is.

**Privileged** — it sees ``info["omega_desired"]``, which no real controller can: an upper bound for
the frequency-tracking metrics, never a method. Leaderboards mark its rows.
"""

from __future__ import annotations

import numpy as np

from baselines.base import ActionMap, BaseAgent


class OracleAgent(BaseAgent):
    name = "oracle"
    privileged = True

    def train(self, env_factory, budget_steps: int = 0, seed: int = 0) -> None:
        env = env_factory()
        self.actions = ActionMap.of(env)
        icpg = env.unwrapped.icpg_params  # kept as state so a loaded oracle needs no env
        self.state = {"omega_ss": icpg.omega_ss, "psi_omega": icpg.psi_omega}
        env.close()

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        # ICPGParams.energy_for_frequency: the constant E_eff whose steady state is ω_d
        e = (float(info["omega_desired"]) - self.state["omega_ss"]) / self.state["psi_omega"]
        return self._require_bound().for_effective_energy(e, float(obs[0]))
