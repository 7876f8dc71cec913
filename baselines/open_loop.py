"""The open-loop probe: one gait-frequency schedule ω(t) for every wearer, read off the clock alone —
the strongest policy that reads no observation, and so a bar every ranked row must clear.

It is tuned on the training split's published distribution (the task file's draws of desired
frequencies, change times and bands, sampled without physics, ``draws`` of them): in every
``bin_s`` of episode time it holds the frequency that is inside the wearer's band for the largest
share of the draws' scored time (after each segment's settling allowance, as the score counts it),
and sets the E_eff whose iCPG steady state that frequency is. It reads the episode clock
(``info["time_s"]``, which any controller has) and nothing else, so the board can check that no
policy of its kind scores more than a tenth of the oracle–random range. The step budget is not used:
the task definition is public, so its distribution is free to tune on.
"""

from __future__ import annotations

import numpy as np

from baselines.base import BaseAgent
from exo_hri_bench.icpg import metrics

#: The frequencies the schedule chooses from (rad/s): the range every task's schedules draw from.
FREQUENCY_GRID_RAD_S = np.round(np.arange(1.0, 2.6 + 1e-9, 0.005), 4)


def best_schedule(draws, duration_s: float, bin_s: float, settle_s: float = metrics.SETTLE_S) -> np.ndarray:
    """Per ``bin_s`` of episode time, the grid frequency in band for the largest share of the scored
    time of ``draws`` (:class:`~exo_hri_bench.specs.taskspec.EpisodeDraw`, band None: 0.05 rad/s)."""
    n_bins = max(1, int(np.ceil(duration_s / bin_s - 1e-9)))
    t = np.arange(0.05, n_bins * bin_s, 0.1)  # agent-period midpoints
    hits = np.zeros((n_bins, FREQUENCY_GRID_RAD_S.size))
    for d in draws:
        starts, ends = metrics.segment_bounds(len(d.schedule), d.segment_s)
        band = 0.05 if d.band_rad_s is None else d.band_rad_s
        k = metrics.segment_index(t, starts)
        scored = (t > starts[k] + settle_s) & (t < ends[k])
        for i in np.flatnonzero(scored):
            hits[int(t[i] // bin_s)] += np.abs(FREQUENCY_GRID_RAD_S - d.schedule[k[i]]) <= band
    return FREQUENCY_GRID_RAD_S[np.argmax(hits, axis=1)]


class OpenLoopAgent(BaseAgent):
    name = "open_loop"
    #: It acts on the clock alone: the board's bound on policies that read nothing applies to it.
    reads_observation = False

    def __init__(self, draws: int = 2000, bin_s: float = 0.5, **config) -> None:
        if not (isinstance(draws, int) and draws >= 1):
            raise ValueError(f"OpenLoopAgent.draws must be an int >= 1 (got {draws!r})")
        if not (np.isfinite(bin_s) and bin_s >= 0.1):
            raise ValueError(f"OpenLoopAgent.bin_s must be >= 0.1 s (got {bin_s!r})")
        super().__init__(draws=draws, bin_s=float(bin_s), **config)

    def train(self, env_factory, budget_steps: int | None = None, seed: int = 0) -> OpenLoopAgent:
        self.bind(env_factory)
        env = env_factory()
        base = env.unwrapped
        spec, start = base.task_spec, base.icpg_params.omega_ss
        rng = np.random.default_rng(seed)
        draws = [spec.episode("train", rng, start) for _ in range(self.config["draws"])]
        omega = best_schedule(draws, spec.duration_s, self.config["bin_s"])
        self.state = {"bin_s": self.config["bin_s"], "omega_rad_s": [float(w) for w in omega],
                      "e_eff_j": [float(base.energy_for_frequency(w)) for w in omega]}
        env.close()
        return self

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        amap = self._require_bound()
        if info is None or "time_s" not in info:
            raise ValueError("OpenLoopAgent.act needs info['time_s'] (the episode clock)")
        e = self.state["e_eff_j"]
        return amap.for_energy(e[min(int(float(info["time_s"]) / self.state["bin_s"]), len(e) - 1)])
