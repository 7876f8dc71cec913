"""The compiled plant (csrc/plant.c) and the period's compiled scoring (csrc/score.c) restated in
Python: drop-in stand-ins for :class:`~exo_hri_bench.simulator.plant.CompiledPlant` and
:class:`~exo_hri_bench.simulator.score.CompiledScore` that the tests put in their place.

The user (:class:`~exo_hri_bench.user.interacting.InteractingUser`'s configuration and episode
state): every ``pulse_period`` physics steps they compare the cadence they perceived
``reaction_delay`` ago with their desired frequency and assist (+1), resist (−1) or relax (0) for a
pulse; while acting they ask each hip and knee for ``effort_nm`` · tanh(motion / velocity_scale)
along the gait's motion, solved into muscle excitations at the solve rate; excitations reach the
muscles a neural delay later, through the 3CC-r fatigue model when configured. MuJoCo steps through
:meth:`SimulatedExo.step_block`. The C loop performs the same operations in the same order (numpy's
pairwise sum restated, no fused multiply-add), so the tests compare them exactly.
"""

from __future__ import annotations

import math
from collections import deque
from contextlib import contextmanager
from unittest import mock

import numpy as np

from exo_hri_bench.icpg.energy import continue_energy
from exo_hri_bench.model.physics import EXO_OF_SPANNED, HUMAN_JOINT_ORDER, HUMAN_SPANNED
from exo_hri_bench.user.interacting import pulse_direction

from . import fatigue as fatigue_oracle
from .redundancy import ActiveSetSolve


def gait_motion(exo_velocity: np.ndarray) -> np.ndarray:
    """The gait's joint velocities as the user feels them, HUMAN_JOINT_ORDER (…, 6), from the exo's
    reference joint velocities (…, 4): hips and knees as the exo moves them, ankles 0."""
    v = np.asarray(exo_velocity, float)
    out = np.zeros(v.shape[:-1] + (len(HUMAN_JOINT_ORDER),))
    out[..., HUMAN_SPANNED] = v[..., EXO_OF_SPANNED]
    return out


class PythonUser:
    """The interacting user's per-physics-step behaviour, from an InteractingUser just reset."""

    def __init__(self, user, physics) -> None:
        self.user, self._phys = user, physics
        c = user.step_counts()
        self._every, self._period, self._pulse = c["every"], c["period"], c["pulse"]
        self._k, self._next_pulse, self._pulse_left, self.direction = 0, user.first_pulse_step, 0, 0.0
        self._seen = deque([user.omega0] * (c["perception"] + 1), maxlen=c["perception"] + 1)
        n = len(user.solver.capacity)
        self._zeros, self._zero_torque = np.zeros(n), np.zeros(len(HUMAN_JOINT_ORDER))
        self._excitation, self.desired_torque = self._zeros, self._zero_torque
        self._queue = deque([self._zeros] * (c["neural"] + 1), maxlen=c["neural"] + 1)
        self._last_drive = None
        #: The solve the compiled loop runs (an attribute, so a test can spy on it).
        self.solve = ActiveSetSolve(user.solver)

    @property
    def pushing(self) -> float:
        return self.direction if self._pulse_left > 0 else 0.0

    def control(self, omega: float, omega_desired: float, motion: np.ndarray) -> None:
        """One physics step: perceive ``omega``, decide at a pulse time, drive the muscles."""
        u = self.user
        self._seen.append(omega)
        if self._k == self._next_pulse:
            self._next_pulse += self._period
            self.direction = pulse_direction(self._seen[0], omega_desired, u.band)
            self._pulse_left = self._pulse if self.direction else 0
        pushing = self._pulse_left > 0
        if self._k % self._every == 0:
            if pushing:
                c = u.config
                # math.tanh: the C library's, which csrc/plant.c calls (numpy's SIMD tanh differs in the last bit)
                shape = np.array([math.tanh(x) for x in (motion / c.velocity_scale_rad_s).tolist()])
                self.desired_torque = self.direction * c.effort_nm * u.acting_joints * shape
                self._excitation = self.solve(self.desired_torque)
            elif self._excitation is not self._zeros:
                self.desired_torque, self._excitation = self._zero_torque, self._zeros
        self._queue.append(self._excitation)
        drive = self._queue[0]
        if u.fatigue is not None:  # the excitation asked for is the target load; M_A is what arrives
            drive = fatigue_oracle.step(u.fatigue, drive, u.dt)
            self._phys.set_muscle_excitations(drive)
        elif drive is not self._last_drive:  # held between solves: written on change only
            self._phys.set_muscle_excitations(drive)
            self._last_drive = drive
        if pushing:
            self._pulse_left -= 1
        self._k += 1


class PythonPlant:
    """:class:`CompiledPlant`'s interface (``run``, ``reset``, ``diverged``, ``fallbacks``, timing)."""

    def __init__(self, physics, device, user, n_max: int, probes: tuple[str, ...]) -> None:
        from exo_hri_bench.simulator.device import SimulatedExo

        exo = SimulatedExo(physics, device.sensors)  # the Python stepping of the device's drives and samples
        self.physics, self.exo, self.user, self.n_max, self.probes = physics, exo, user, n_max, tuple(probes)
        self._warnings = physics.data.ptr.warning.number
        self.diverged, self.fallbacks, self.last = False, 0, None

    def reset(self, last_targets: np.ndarray) -> None:
        self._q_ref_last = np.array(last_targets, float)
        self._user = PythonUser(self.user, self.physics)

    @property
    def pushing(self) -> float:
        return self._user.pushing

    def set_band(self, band: float) -> None:
        """The band: this plant reads the user's own (``SimulatedDevice.set_band`` sets it first)."""
        assert self.user.band == band

    def time_physics(self, on: bool) -> None:
        self.exo.physics_wall_s = 0.0 if on else None

    @property
    def physics_wall_s(self) -> float:
        return self.exo.physics_wall_s

    def run(self, targets: np.ndarray, omega: np.ndarray, omega_desired: float | None) -> dict:
        n, user, d = len(omega), self._user, self.physics.data.ptr
        before = int(np.add.reduce(self._warnings))
        motion = gait_motion(np.diff(np.vstack([self._q_ref_last[None], targets]), axis=0) / self.exo.sensors.config.dt)
        pushing = np.empty(n)

        def plant_step(i: int) -> None:
            w = float(omega[i])
            user.control(w, w if omega_desired is None else omega_desired, motion[i])
            pushing[i] = user.pushing

        raw, dense = self.exo.step_block(n, plant_step, targets, self.probes)
        true, truth, v, qvel, probes = self.exo.block_samples(raw, dense)
        self.diverged = int(np.add.reduce(self._warnings)) > before or (
            not math.isfinite(float(np.add.reduce(d.qacc))) and not np.isfinite(d.qacc).all())
        self._q_ref_last = targets[-1].copy()
        self.last = {"true": true, "truth": truth, "v": v, "qvel": qvel, "pushing": pushing, "probes": probes}
        return self.last


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A contiguous ascending index as a slice, as csrc/score.c reads it (any other as it is)."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


class PythonScore:
    """:class:`CompiledScore`'s interface: the true interaction energy, the estimate's total and the
    episode's record from the plant's last block."""

    def __init__(self, plant, dt: float, muscle_act: np.ndarray, human_dof: np.ndarray) -> None:
        self.plant, self.dt = plant, dt
        self._muscle_act, self._human_dof = muscle_act, _as_slice(human_dof)
        self.reset()

    def reset(self) -> None:
        # (e_est_raw, e_true_raw, p_true_last, e_base, e_true_base, energy, energy_true): ENERGIES
        self._e = [0.0] * 7
        self._record = None

    def set_baselines(self, e_est: float, e_true: float) -> None:
        self._e[3], self._e[4] = e_est, e_true

    def carried(self) -> tuple[float, ...]:
        return tuple(self._e)

    def bind_record(self, record) -> None:
        self._record = record

    def run(self, tick, e_eff, omega_desired, roll, q_ref, tau_est, energy_est) -> None:
        out, e = self.plant.last, self._e
        tau_true, v_true = out["truth"], out["v"]
        p_true = np.add.reduce(tau_true * v_true, axis=1)
        e_true = continue_energy(p_true, e[2], e[1], self.dt)
        e_est = np.add.reduce(energy_est, axis=1)
        e[2], e[0], e[1] = p_true[-1], float(e_est[-1]), float(e_true[-1])
        r = self._record
        if r is None:
            return
        e_est, e_true = e_est - e[3], e_true - e[4]
        e[5], e[6] = float(e_est[-1]), float(e_true[-1])
        k, hd = slice(tick, tick + len(q_ref)), self._human_dof
        r["omega"][k, 0], r["omega_desired"][k, 0] = roll["omega"], omega_desired
        r["rho"][k, 0], r["omega_ddot"][k, 0] = roll["rho"], roll["omega_ddot"]
        r["energy"][k, 0], r["energy_true"][k, 0], r["e_eff"][k, 0] = e_est, e_true, e_eff
        r["user_pushing"][k, 0] = out["pushing"]
        # (the fancy index lays the copy out column by column, so this sum runs sequentially per row,
        # as csrc/score.c sums)
        r["activation_sq"][k, 0] = np.sum(out["probes"]["act"][:, self._muscle_act] ** 2, axis=1)
        r["human_power"][k] = out["probes"]["qfrc_actuator"][:, hd] * out["qvel"][:, hd]
        r["exo_q"][k] = out["true"][:, :4]
        r["exo_q_ref"][k] = q_ref
        r["tau_hri_true"][k], r["tau_hri_est"][k] = tau_true, tau_est


@contextmanager
def python_plant():
    """Within the block, new :class:`Episode` s run this module's plant and score in place of C's
    (each keeps them after the block)."""
    with mock.patch("exo_hri_bench.simulator.device.CompiledPlant", PythonPlant), \
            mock.patch("exo_hri_bench.control.episode.CompiledScore", PythonScore):
        yield
