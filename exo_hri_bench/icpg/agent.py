"""The agent's step, defined once for the reduced env and the physics tasks: its period, the paper's
state (E, E_avg, ω, ω_avg) with its moving averages, and the map from a normalized action to E_eff.

The paper's agent decides at 10 Hz (Sec. IV) and observes E and ω with their 10 s moving averages
(Sec. III-B). The action a ∈ [−1, 1] sets E_eff in one of two modes:

| mode | E_eff |
|---|---|
| ``energy`` | a · ``e_eff_max_j`` (J) |
| ``gain`` | ``gain_max`` ** a · E (a log gain; a = 0 is the ACPG, E_eff = E) |
| ``residual`` | E + a · ``e_eff_max_j`` (J; a = 0 is the ACPG, the action adds or removes energy) |

``residual`` is a residual policy around the ACPG (as residual RL learns a correction to a
hand-made controller): an untrained actor, whose outputs sit near 0, starts at the ACPG, and a
constant offset (what the weak user needs) is one number, as in ``energy`` mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exo_hri_bench.icpg.energy import MovingAverage
from exo_hri_bench.validation import ConfigError, require_action_scales

#: Agent period (s): the paper's 10 Hz.
AGENT_DT_S = 0.1
#: Window of E_avg and ω_avg (s): the paper's 10 s.
AVERAGE_WINDOW_S = 10.0
ACTION_MODES = ("energy", "gain", "residual")
#: Default E_eff scale of the ``energy`` action (J): a ∈ [−1, 1] ↔ E_eff ∈ [−250, 250] J, which spans
#: ω from Ω − 1.8 to the barrier (ψ_ω = 0.0072 rad/s per J).
E_EFF_MAX_J = 250.0
#: Default largest gain of the ``gain`` action.
GAIN_MAX = 100.0


@dataclass(frozen=True)
class ActionMap:
    """A normalized action ↔ E_eff, in an env's action mode (read one from an env with :meth:`of`)."""

    mode: str = "energy"
    e_eff_max_j: float = E_EFF_MAX_J
    gain_max: float = GAIN_MAX

    @classmethod
    def checked(cls, owner: str, mode: str, e_eff_max_j: float, gain_max: float) -> ActionMap:
        """An env's action map from its arguments, each validated (a ConfigError naming ``owner``)."""
        if mode not in ACTION_MODES:
            raise ConfigError(f"{owner}.action_mode must be one of {ACTION_MODES} (got {mode!r})")
        require_action_scales(owner, e_eff_max_j, gain_max)
        return cls(mode, float(e_eff_max_j), float(gain_max))

    @classmethod
    def of(cls, env) -> ActionMap:
        """The action semantics of ``env`` (either iCPG env, wrapped or not)."""
        base = env.unwrapped
        return cls(getattr(base, "action_mode", "energy"), float(getattr(base, "e_eff_max_j", E_EFF_MAX_J)),
                   float(getattr(base, "gain_max", GAIN_MAX)))

    def effective_energy(self, a: float, energy: float) -> float:
        """E_eff (J) for an action ``a`` ∈ [−1, 1] when the user's energy is ``energy`` (J)."""
        if self.mode == "energy":
            return a * self.e_eff_max_j
        if self.mode == "residual":
            return energy + a * self.e_eff_max_j
        return (self.gain_max ** a) * energy

    def for_energy(self, e_eff_j: float, dtype=np.float32) -> np.ndarray:
        """Energy mode: the action giving E_eff = ``e_eff_j`` (clipped to the box)."""
        if self.mode != "energy":
            raise ValueError("for_energy needs an env in 'energy' action mode")
        return self.energy_action(e_eff_j, dtype)

    def energy_action(self, e_eff_j: float, dtype=np.float32) -> np.ndarray:
        """The ``energy``-mode action for E_eff = ``e_eff_j`` at this map's scale, whatever its mode."""
        x = e_eff_j / self.e_eff_max_j
        return np.array([min(max(x, -1.0), 1.0)], dtype)  # np.clip's value (NaN kept), ten times cheaper

    def for_gain(self, gain: float, energy: float) -> np.ndarray:
        """E_eff = gain · E in either mode."""
        if self.mode == "gain":
            return np.array([np.clip(np.log(gain) / np.log(self.gain_max), -1.0, 1.0)], np.float32)
        if self.mode == "residual":
            return self.energy_action((gain - 1.0) * energy)
        return self.for_energy(gain * energy)

    def for_effective_energy(self, e_eff_j: float, energy: float) -> np.ndarray:
        """E_eff = ``e_eff_j`` in either mode; gain mode can only scale E, so it takes the closest
        positive gain (1 when E ≈ 0)."""
        if self.mode == "energy":
            return self.for_energy(e_eff_j)
        if self.mode == "residual":
            return self.energy_action(e_eff_j - energy)
        return self.for_gain(max(e_eff_j / energy, 1e-9) if abs(energy) > 1e-6 else 1.0, energy)

    def to_dict(self) -> dict:
        return {"mode": self.mode, "e_eff_max_j": self.e_eff_max_j, "gain_max": self.gain_max}


class ActionMapped:
    """The action semantics of an env or task that holds an :class:`ActionMap` as ``action_map``,
    as the attributes users and :meth:`ActionMap.of` read."""

    action_map: ActionMap

    @property
    def action_mode(self) -> str:
        return self.action_map.mode

    @property
    def e_eff_max_j(self) -> float:
        return self.action_map.e_eff_max_j

    @property
    def gain_max(self) -> float:
        return self.action_map.gain_max


class PaperState:
    """The moving averages of the paper's state, E_avg and ω_avg over :data:`AVERAGE_WINDOW_S`, updated
    once per agent step."""

    def __init__(self) -> None:
        window = round(AVERAGE_WINDOW_S / AGENT_DT_S)
        self._e_avg, self._w_avg = MovingAverage(window), MovingAverage(window)

    def reset(self, energy: float, omega: float) -> None:
        self._e_avg.reset(energy)
        self._w_avg.reset(omega)

    def update(self, energy: float, omega: float) -> tuple[float, float]:
        """Add one agent step's E and ω; returns (E_avg, ω_avg)."""
        return self._e_avg.update(energy), self._w_avg.update(omega)

    @property
    def energy_avg(self) -> float:
        return self._e_avg.value

    @property
    def omega_avg(self) -> float:
        return self._w_avg.value

