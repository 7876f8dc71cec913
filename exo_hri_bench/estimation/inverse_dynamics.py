"""Interaction torque estimated the way a device would: inverse dynamics of the exo (paper eq. 1).

    τ̂_HRI = M(q)q̈ + C(q, q̇)q̇ + G(q) − τ_motor + b·q̇          (exo joints)

with the exo's Pinocchio model (:mod:`exo_hri_bench.estimation.exo_dynamics`), ``b`` the joint damping Pinocchio's
``rnea`` leaves out, and q̇, q̈ from a causal Kalman differentiator (:mod:`exo_hri_bench.estimation.filters`)
over the encoder samples; the hip module's pitch comes from the IMU tilt through the same filter
and its linear acceleration from the IMU accelerometer. Only sensor samples enter: the estimator
never reads the simulator's accelerations or forces.

What else inverse dynamics picks up: the simulator's exo joints also feel joint-limit (hard-stop)
constraint forces, and a real device friction and model error. In this benchmark the exo has no
friction loss, and trials keep the joints inside their limits (the nominal gait uses 0–70° of a
0–110° knee range), so the residual is sensor noise, filter lag and — when configured — model
mismatch; a hard-stop event would show up as estimated interaction torque, as it would on a device.
The estimator's model has no ankle-foot orthosis (its passive joint has no encoder): with
``SceneConfig(afo=True)`` the orthosis's mass and spring appear as model error.

Faults raise :class:`SensorFault` (a ``ValueError``): a non-finite sample, a time that does not
advance, or a gap longer than ``SensorConfig.timeout_s``. The estimator's state is untouched by a
rejected sample, so a caller can skip it and carry on.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from exo_hri_bench import native
from exo_hri_bench.estimation.exo_dynamics import ExoDynamics
from exo_hri_bench.estimation.filters import ConstantAccelerationFilter
from exo_hri_bench.estimation.sensors import SensorConfig, SensorSample
from exo_hri_bench.validation import bounded, check_bounds


class SensorFault(ValueError):
    """A sensor sample the estimator refuses; the message says what is wrong."""


@dataclass(frozen=True)
class FilterConfig:
    """Kalman differentiator tuning: white-jerk spectral densities ((rad/s³)²·s) and the floor on
    the measurement variance used when a sensor is noise-free (so the filter stays defined)."""

    joint_jerk_psd: float = bounded(2e4, 0.0, 1e12, low_open=True)
    pitch_jerk_psd: float = bounded(2e3, 0.0, 1e12, low_open=True)
    min_measurement_var: float = bounded(1e-10, 0.0, 1.0, low_open=True)

    def __post_init__(self) -> None:
        check_bounds(self)


class Estimate:
    """One estimator output: time, τ̂_HRI per joint (N·m, order joints.JOINTS), filtered q̇ (rad/s), and the
    streamed interaction energy per joint and in total (J, eq. 3)."""

    __slots__ = ("t", "torque", "velocity", "energy")

    def __init__(self, t: float, torque: np.ndarray, velocity: np.ndarray, energy: np.ndarray) -> None:
        self.t, self.torque, self.velocity, self.energy = t, torque, velocity, energy

    @property
    def energy_total(self) -> float:
        return float(self.energy.sum())


_address, _over = ctypes.addressof, ctypes.c_double.from_buffer  # an array's address, cheaply
_I, _D, _DP, _IP = ctypes.c_int, ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)


#: ``EstimatorBlock`` of csrc/estimator.c, built from the table C states (csrc/reflect.h).
_EstimatorBlock = native.structure("estimator")


class InverseDynamicsEstimator:
    """Streams τ̂_HRI and E(t) from exo sensor samples, one update per sample or a block at a time.

    Each filter channel (four joints, and the hip module's pitch when it floats) is a 3-state Kalman
    differentiator; all channels advance together, one sample after another, in C
    (csrc/estimator.c, with the checks, the torque and the energy), so a block and a stream of the
    same samples give the same numbers bit for bit. Pinocchio's batched inverse dynamics runs once
    per block. The numpy statement of the block is the tests' oracle (tests/oracle/estimator.py).
    """

    name = "inverse_dynamics"

    def __init__(self, dynamics: ExoDynamics, sensors: SensorConfig, filters: FilterConfig | None = None) -> None:
        self.dynamics = dynamics
        self.sensors = sensors
        self.filters = f = filters or FilterConfig()
        var_q = max(sensors.encoder_noise_rad**2 + sensors.encoder_step_rad**2 / 12.0, f.min_measurement_var)
        var_p = max(sensors.tilt_noise_rad**2, f.min_measurement_var)
        # Channels: (filter, index of its measurement in SensorSample.values, DOF in the dynamics);
        # the joint channels first, in joints.JOINTS order (csrc/estimator.c relies on it).
        channels = [(ConstantAccelerationFilter(1, sensors.dt, f.joint_jerk_psd, var_q), j, int(dof))
                    for j, dof in enumerate(dynamics.joint_dofs)]
        self.n_values = 8
        if dynamics.floating:
            channels.append((ConstantAccelerationFilter(1, sensors.dt, f.pitch_jerk_psd, var_p), 8, 2))
            self.n_values = 12  # ... and the IMU's linear accelerations (columns 10, 11) are q̈ of root x, z
        self._nc, self._nv = len(channels), dynamics.nv
        # (12, channels): the transition's nine entries row by row, then the gain, one row per entry,
        # so every product of a step is one elementwise product over the channels.
        self._coef = np.ascontiguousarray(np.vstack([
            np.array([filt.transition.ravel() for filt, _, _ in channels]).T,
            np.array([filt.gain for filt, _, _ in channels]).T]))
        self._rows = tuple(self._coef)  # the same numbers, as row views (the oracle's)
        self._meas = np.array([meas for _, meas, _ in channels], np.int32)
        self._dof = np.array([dof for _, _, dof in channels], np.int32)
        self._jd = dynamics.joint_dofs
        self._damping = np.ascontiguousarray(dynamics.damping[self._jd], float)
        self._width = 3 * self._nv + 8  # an output row: [q | q̇ | q̈ | damping·q̇ − τ_motor | q̇ joints]
        self._pin, self._model, self._data = dynamics._pin, dynamics.model, dynamics.data
        self._timeout = float(sensors.timeout_s)
        if not hasattr(self._pin, "rneaInParallel"):
            raise ImportError(f"the estimator needs Pinocchio's batched RNEA (rneaInParallel, Pinocchio >= 3); "
                              f"this Pinocchio is {getattr(self._pin, '__version__', '?')}")
        self._native_blocks: dict[int, dict] = {}
        self._one = (np.empty(1), np.empty((1, self.n_values)))  # update()'s block of one sample
        self.reset()

    def reset(self) -> None:
        if "_x" not in self.__dict__:  # filter states (position, rate, acceleration) × channels; kept in
            self._x = np.zeros((3, self._nc))  # place: the compiled filter holds a pointer to it
            self._energy, self._last_power = np.zeros(4), np.zeros(4)  # carried, in place likewise
        self._x[:] = 0.0
        self._energy[:], self._last_power[:] = 0.0, 0.0
        self._t: float | None = None
        self._last_row = np.zeros(self._width)

    @property
    def last_state(self) -> np.ndarray:
        """(q, q̇, q̈) of the dynamics' DOFs at the last sample, as fed to ``rnea`` (a copy)."""
        return self._last_row[:3 * self._nv].copy()

    @property
    def joint_velocities(self) -> np.ndarray:
        """The filtered q̇ of the four joints at the last sample (rad/s, order joints.JOINTS)."""
        return self._x[1, :4].copy()

    def _fault(self, s: SensorSample) -> SensorFault:
        """The precise complaint about a sample that failed the fast checks."""
        names = ("encoder angles", "motor torques", "IMU")
        for k, name in enumerate(names[: self.n_values // 4]):
            part = s.values[4 * k: 4 * k + 4]
            if not np.all(np.isfinite(part)):
                return SensorFault(f"sensor sample has non-finite {name}: {part!r}")
        return SensorFault(f"sensor sample time is not finite ({s.t!r})")

    def _time_fault(self, before: float, t: float) -> SensorFault:
        """The complaint about a sample at ``t`` after one at ``before`` that failed the time checks."""
        if not t - before > 0.0:
            return SensorFault(f"sensor time went backwards or repeated ({before} -> {t})")
        return SensorFault(f"sensor gap of {(t - before) * 1e3:.1f} ms exceeds the "
                           f"{self.sensors.timeout_s * 1e3:.0f} ms timeout")

    def update(self, s: SensorSample) -> Estimate:
        """One sample: :meth:`update_block` of a block of one (the same numbers)."""
        vals = s.values
        if vals.shape != (self.n_values,):
            raise SensorFault(f"sensor sample needs {self.n_values} values (q, motor torque"
                              f"{', IMU' if self.n_values == 12 else ''}), got {vals.shape}")
        t, one = self._one
        t[0], one[0] = s.t, vals  # (kept buffers: the compiled block's addresses stay set)
        tau, vel, energy = self.update_block(t, one)
        return Estimate(float(t[0]), tau[0], vel[0], energy[0])

    def _checked_gaps(self, t: np.ndarray, values: np.ndarray, first: bool) -> np.ndarray:
        """The block's sample spacings (0 before a first sample); raises :class:`SensorFault` naming a
        non-finite sample or a bad spacing."""
        bad = ~(np.isfinite(values).all(axis=1) & np.isfinite(t))
        if bad.any():
            i = int(np.argmax(bad))
            raise self._fault(SensorSample(t[i], values[i, :4], values[i, 4:8],
                                           values[i, 8:] if self.n_values == 12 else None))
        times = t if first else np.concatenate([[self._t], t])
        gaps = times[1:] - times[:-1]
        if len(gaps) and not (np.min(gaps) > 0.0 and np.max(gaps) <= self._timeout):
            k = int(np.argmax((gaps <= 0.0) | (gaps > self._timeout)))
            raise self._time_fault(times[k], times[k + 1])
        return np.concatenate([[0.0], gaps]) if first else gaps

    def _rnea_buffer(self, n: int) -> np.ndarray:
        """The batched RNEA's (nv, n) output for blocks of ``n`` (one model copy for its one thread)."""
        if "_pool" not in self.__dict__:
            self._pool, self._rnea_out = self._pin.ModelPool(self._model, 1), {}
        if n not in self._rnea_out:
            self._rnea_out[n] = np.zeros((self._model.nv, n), order="F")
        return self._rnea_out[n]

    def _native_block(self, n: int) -> dict:
        """Buffers and the C arguments (csrc/estimator.c's ``EstimatorBlock``, made once) for blocks of
        ``n`` samples; a call sets only the block's times, values and the last time."""
        if n not in self._native_blocks:
            nv, ptr = self._nv, native.pointer
            rnea_out = self._rnea_buffer(n)  # (and the model pool it runs on)
            b = {"gaps": np.empty(n), "y": np.empty((n, self._width)), "tau": np.empty((n, 4)),
                 "vel": np.empty((n, 4)), "energy": np.empty((n, 4))}
            b["y_q"], b["y_v"], b["y_a"] = b["y"][:, :nv], b["y"][:, nv:2 * nv], b["y"][:, 2 * nv:3 * nv]
            # (the RNEA output is (nv, n) in column order: its transpose is a C-ordered view of it)
            b["args"] = args = _EstimatorBlock(
                n=n, width=self.n_values, first=0, channels=self._nc, nv=nv, floating=int(self.n_values == 12),
                n_y=self._width, torque_col=3 * nv, timeout=self._timeout, coef=ptr(self._coef),
                damping=ptr(self._damping), rnea=ptr(rnea_out.T), meas=ptr(self._meas, native.INTS),
                dof=ptr(self._dof, native.INTS), x=ptr(self._x), y=ptr(b["y"]),
                gaps=ptr(b["gaps"]), last_power=ptr(self._last_power), energy=ptr(self._energy), tau=ptr(b["tau"]),
                vel=ptr(b["vel"]), energy_out=ptr(b["energy"]))
            b["ref"], b["inputs"] = ctypes.byref(args), (None, None)
            b["rnea"] = (1, self._pool, b["y_q"].T, b["y_v"].T, b["y_a"].T, rnea_out)  # _rnea_block's call
            self._native_blocks[n] = b
        return self._native_blocks[n]

    def update_block(self, t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update` over samples ``values`` (n, n_values) at times ``t`` (n,), the same numbers
        bit for bit at a fraction of the per-sample cost. Returns τ̂_HRI, q̇ and the energy per joint
        after each sample, (n, 4) each. A faulty sample rejects the whole block, state untouched."""
        t, values = np.asarray(t, float), np.asarray(values, float)
        n = len(t)
        if values.shape != (n, self.n_values):
            raise SensorFault(f"sensor block needs shape ({n}, {self.n_values}), got {values.shape}")
        if n == 0:
            return np.empty((0, 4)), np.empty((0, 4)), np.empty((0, 4))
        first = self._t is None
        t, values = np.ascontiguousarray(t), np.ascontiguousarray(values)  # (copies only if strided)
        nb = self._native_block(n)
        args = nb["args"]
        if t is not nb["inputs"][0] or values is not nb["inputs"][1]:  # (the sensors reuse their buffers)
            try:  # (both float64 and C-contiguous)
                args.t, args.values = _address(_over(t)), _address(_over(values))
            except TypeError:  # a read-only buffer
                args.t, args.values = t.ctypes.data, values.ctypes.data
            nb["inputs"] = (t, values)  # held, so that their addresses stay theirs
        args.first, args.t_last = int(first), 0.0 if first else self._t
        if native.LIB.exo_estimator_filter(nb["ref"]):
            self._checked_gaps(t, values, first)  # finds and names the fault
            raise SensorFault("sensor block rejected")  # (not reached: the line above names it)
        self._pin.rneaInParallel(*nb["rnea"])  # Pinocchio's batched RNEA, its arguments made once
        native.LIB.exo_estimator_energy(nb["ref"])  # carries self._energy and self._last_power in place
        self._t = float(t[-1])
        self._last_row = nb["y"][-1]  # (a view: last_state copies it, the next block overwrites it)
        return nb["tau"].copy(), nb["vel"].copy(), nb["energy"].copy()
