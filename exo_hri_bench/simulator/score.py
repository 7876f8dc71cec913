"""The end of an agent period compiled (``csrc/score.c``): the true interaction energy, the estimated
energy's total and the episode's scoring record, written straight from the compiled plant's sample
buffers, about twenty numpy calls fewer per period than numpy would take. The one implementation; its
Python statement is the tests' oracle (tests/oracle/plant.py: ``PythonScore``; the whole-episode
tests compare every record channel bit for bit).
"""

from __future__ import annotations

import ctypes

import numpy as np

from exo_hri_bench import native
from exo_hri_bench.native import pointer as _ptr
from exo_hri_bench.simulator.plant import MAX_MUSCLES, MOTORS

MAX_HUMAN = native.limit("max_human")
#: The record's channels in csrc/score.c's order (every one but ``t``, which reset fills), read from C.
CHANNELS = native.names(native.LIB.exo_score_channel)
#: csrc/score.c's carried energies, read from C.
ENERGIES = native.names(native.LIB.exo_score_energy)
_STAGED = ("omega", "rho", "omega_ddot", "q_ref", "tau_est", "energy_est")


#: ``ScoreBlock`` of csrc/score.c, built from the table C states (csrc/reflect.h).
_ScoreBlock = native.structure("score")


class CompiledScore:
    """Scores the periods of a :class:`~exo_hri_bench.simulator.plant.CompiledPlant`'s loop: reads its
    sample buffers, and the period's staged inputs (:meth:`run` copies them in)."""

    def __init__(self, plant, dt: float, muscle_act: np.ndarray, human_dof: np.ndarray) -> None:
        lib = native.LIB
        if len(muscle_act) > MAX_MUSCLES or len(human_dof) > MAX_HUMAN:
            raise ValueError(f"the compiled score takes at most {MAX_MUSCLES} muscles and {MAX_HUMAN} human DOFs")
        s = self._s = _ScoreBlock()
        n_max = plant.n_max
        self.energies = np.zeros(len(ENERGIES))
        s.dt, s.energies = dt, _ptr(self.energies)
        self.staged = {name: np.empty((n_max, MOTORS) if name in ("q_ref", "tau_est", "energy_est") else n_max)
                       for name in _STAGED}
        for name, arr in self.staged.items():
            setattr(s, name, _ptr(arr))
        out, probes = plant.out, plant.probe_out
        self._buffers = (out, probes)  # C reads them: keep them alive with this object
        s.true_values, s.truth, s.v = _ptr(out["true"]), _ptr(out["truth"]), _ptr(out["v"])
        s.qvel, s.pushing = _ptr(out["qvel"]), _ptr(out["pushing"])
        s.act, s.qfrc = _ptr(probes["act"]), _ptr(probes["qfrc_actuator"])
        s.true_width, s.nv, s.n_act = out["true"].shape[1], out["qvel"].shape[1], probes["act"].shape[1]
        s.n_muscles, s.n_human = len(muscle_act), len(human_dof)
        s.muscle_act[: len(muscle_act)] = [int(i) for i in muscle_act]
        s.human_dof[: len(human_dof)] = [int(i) for i in human_dof]
        self._record = None
        self._run = lib.exo_score_block
        self._ref = ctypes.byref(s)

    def reset(self) -> None:
        """A new episode: nothing carried, no record (the warm-up)."""
        self.energies[:] = 0.0
        self.bind_record(None)

    def set_baselines(self, e_est: float, e_true: float) -> None:
        """The raw energies the episode's record counts from (the end of the warm-up)."""
        self.energies[ENERGIES.index("e_base")], self.energies[ENERGIES.index("e_true_base")] = e_est, e_true

    def carried(self) -> tuple[float, ...]:
        """The energies after the last period, in the order of :data:`ENERGIES`."""
        return tuple(self.energies.tolist())

    def bind_record(self, record: dict[str, np.ndarray] | None) -> None:
        """Write the periods into ``record`` (Episode's channels, C-ordered (n_ticks, width))."""
        self._record = record  # kept alive while C writes into it
        if record is not None:
            for i, name in enumerate(CHANNELS):
                self._s.rec[i] = _ptr(record[name])

    def run(self, tick: int, e_eff: float, omega_desired: float | None, roll: dict, q_ref: np.ndarray,
            tau_est: np.ndarray, energy_est: np.ndarray) -> None:
        """Score the period of ``len(q_ref)`` samples the plant just ran (record row ``tick`` on)."""
        n, st = len(q_ref), self.staged
        st["omega"][:n], st["rho"][:n], st["omega_ddot"][:n] = roll["omega"], roll["rho"], roll["omega_ddot"]
        st["q_ref"][:n], st["tau_est"][:n], st["energy_est"][:n] = q_ref, tau_est, energy_est
        record = self._record is not None
        self._run(self._ref, n, tick, int(record), float(e_eff), 0.0 if omega_desired is None else float(omega_desired))
