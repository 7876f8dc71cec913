"""The constant baseline: one E_eff for the whole episode, whatever the user does — the non-adaptive
yardstick. A constant E_eff settles the iCPG at ω = Ω + ψ_ω·E_eff, one gait frequency for every user
and segment; an agent that does not beat it has not personalized anything.

On a physics task (an env with a task definition) the constant is the frequency in the wearer's
band for the largest share of the scored time of the training split's published draws (the open-loop
probe's tuning, :func:`baselines.open_loop.best_schedule`, with one bin): no env steps are spent. On
the reduced env it is chosen on the training schedule by the leaderboard's score
(``objective="score"``, the default) or the env's return, from a grid of E_eff whose steady-state
frequencies span the schedules' range (1.0–2.6 rad/s), thinned to what the step budget affords.
Energy action mode only: in gain mode E_eff = k·E cannot be held constant.
"""

from __future__ import annotations

import numpy as np

from baselines.base import OBJECTIVES, BaseAgent, budgeted_grid, grid_search

#: The steady-state gait frequencies the default grid's constants give (rad/s): the range every
#: task's schedule draws from (taskspec.FREQUENCY_RANGE), 0.1 rad/s apart.
FREQUENCIES_RAD_S = tuple(float(w) for w in np.linspace(1.0, 2.6, 17))
#: Draws of a physics task's training distribution the constant is tuned on.
DRAWS = 2000


class ConstantAgent(BaseAgent):
    name = "constant"
    #: It reads no observation (the board's bound on such policies applies to it).
    reads_observation = False

    def __init__(self, e_eff_j: float = 0.0, episodes_per_value: int = 2, objective: str = "score", **config) -> None:
        if not np.isfinite(e_eff_j):
            raise ValueError(f"ConstantAgent.e_eff_j must be finite (got {e_eff_j!r})")
        if objective not in OBJECTIVES:
            raise ValueError(f"ConstantAgent.objective must be one of {OBJECTIVES} (got {objective!r})")
        super().__init__(e_eff_j=float(e_eff_j), episodes_per_value=int(episodes_per_value), objective=objective,
                         **config)
        self.state = {"e_eff_j": float(e_eff_j), "tuning": {}}

    @property
    def e_eff_j(self) -> float:
        return float(self.state["e_eff_j"])

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        return self._require_bound().for_energy(self.e_eff_j)

    def train(self, env_factory, budget_steps: int | None = None, seed: int = 0) -> ConstantAgent:
        self.bind(env_factory)
        if self.actions.mode != "energy":
            raise ValueError("the constant baseline needs the env's 'energy' action mode (E_eff = k·E in gain mode "
                             "cannot be constant)")
        env = env_factory()
        base = env.unwrapped
        if getattr(base, "task_spec", None) is not None:  # a physics task
            from baselines.open_loop import best_schedule

            spec = base.task_spec
            rng = np.random.default_rng(seed)
            draws = [spec.episode("train", rng, base.icpg_params.omega_ss) for _ in range(DRAWS)]
            omega = float(best_schedule(draws, spec.duration_s, spec.duration_s)[0])
            env.close()
            self.state = {"e_eff_j": float(base.energy_for_frequency(omega)), "tuning": {"omega_rad_s": omega}}
            return self
        energies = tuple(float(base.energy_for_frequency(w)) for w in FREQUENCIES_RAD_S)
        values, per = budgeted_grid(energies, self.config["episodes_per_value"], budget_steps,
                                    getattr(base, "max_episode_steps", 300), spacing="linear")
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(per)]
        amap = self.actions
        best, tuning = grid_search(env, values, lambda c: lambda obs, info: amap.for_energy(c), seeds,
                                   self.config["objective"])
        env.close()
        self.state = {"e_eff_j": best, "tuning": tuning}
        return self
