"""Interaction torque estimated the way a device would: inverse dynamics of the exo (paper eq. 1).

    τ̂_HRI = M(q)q̈ + C(q, q̇)q̇ + G(q) − τ_motor + b·q̇          (exo joints)

with the exo's Pinocchio model (:mod:`exo_hri_bench.dynamics`), ``b`` the joint damping Pinocchio's
``rnea`` leaves out, and q̇, q̈ from a causal Kalman differentiator (:mod:`exo_hri_bench.filters`)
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

import math
from dataclasses import dataclass

import numpy as np

from exo_hri_bench import native
from exo_hri_bench.dynamics import ExoDynamics
from exo_hri_bench.energy import continue_energy
from exo_hri_bench.filters import ConstantAccelerationFilter
from exo_hri_bench.sensors import SensorConfig, SensorSample
from exo_hri_bench.validation import require_positive


class SensorFault(ValueError):
    """A sensor sample the estimator refuses; the message says what is wrong."""


@dataclass(frozen=True)
class FilterConfig:
    """Kalman differentiator tuning: white-jerk spectral densities ((rad/s³)²·s) and the floor on
    the measurement variance used when a sensor is noise-free (so the filter stays defined)."""

    joint_jerk_psd: float = 2e4
    pitch_jerk_psd: float = 2e3
    min_measurement_var: float = 1e-10

    def __post_init__(self) -> None:
        require_positive(self, "joint_jerk_psd", "pitch_jerk_psd", "min_measurement_var")


class Estimate:
    """One estimator output: time, τ̂_HRI per joint (N·m, order cpg.JOINTS), filtered q̇ (rad/s), and the
    streamed interaction energy per joint and in total (J, eq. 3)."""

    __slots__ = ("t", "torque", "velocity", "energy")

    def __init__(self, t: float, torque: np.ndarray, velocity: np.ndarray, energy: np.ndarray) -> None:
        self.t, self.torque, self.velocity, self.energy = t, torque, velocity, energy

    @property
    def energy_total(self) -> float:
        return float(self.energy.sum())


class InverseDynamicsEstimator:
    """Streams τ̂_HRI and E(t) from exo sensor samples, one update per sample.

    Every filter channel (four joints, and the hip module's pitch when it floats) lives in one
    block-diagonal state-space model, and the per-sample work is a few fused matrix products over one
    buffer ``[filter state, sensor values]``: advance the filter, gather Pinocchio's (q, q̇, q̈), and
    read damping torque, motor torque and velocity — each numpy call costs about a microsecond, so
    their number, not the arithmetic, sets the cost at 200 Hz.
    """

    name = "inverse_dynamics"

    def __init__(self, dynamics: ExoDynamics, sensors: SensorConfig, filters: FilterConfig | None = None) -> None:
        self.dynamics = dynamics
        self.sensors = sensors
        self.filters = f = filters or FilterConfig()
        var_q = max(sensors.encoder_noise_rad**2 + sensors.encoder_step_rad**2 / 12.0, f.min_measurement_var)
        var_p = max(sensors.tilt_noise_rad**2, f.min_measurement_var)
        # Channels: (filter, index of its measurement in SensorSample.values, DOF in the dynamics).
        channels = [(ConstantAccelerationFilter(1, sensors.dt, f.joint_jerk_psd, var_q), j, int(dof))
                    for j, dof in enumerate(dynamics.joint_dofs)]
        self.n_values = 8
        if dynamics.floating:
            channels.append((ConstantAccelerationFilter(1, sensors.dt, f.pitch_jerk_psd, var_p), 8, 2))
            self.n_values = 12
        ns, nv, nz = 3 * len(channels), dynamics.nv, self.n_values
        self._ns, self._nv = ns, nv
        step = np.zeros((ns, ns + nz))  # x⁺ = A x + K z, over the buffer [x, z]
        init = np.zeros((ns, ns + nz))  # first sample: positions = measurements, rates 0
        gather = np.zeros((3 * nv, ns + nz))  # (q, q̇, q̈) of the dynamics from [x⁺, z]
        for c, (filt, meas, dof) in enumerate(channels):
            blk = slice(3 * c, 3 * c + 3)
            step[blk, blk] = filt.transition
            step[blk, ns + meas] = filt.gain
            init[3 * c, ns + meas] = 1.0
            for j in range(3):
                gather[j * nv + dof, 3 * c + j] = 1.0
        if dynamics.floating:  # IMU linear acceleration → q̈ of root_x, root_z
            gather[2 * nv + 0, ns + 10] = 1.0
            gather[2 * nv + 1, ns + 11] = 1.0
        jd = dynamics.joint_dofs
        # rows 0–3: damping·q̇ − τ_motor; rows 4–7: q̇ of the four joints — both read from [x⁺, z]
        extra = np.zeros((8, ns + nz))
        for j, dof in enumerate(jd):
            c = j  # joint channels come first, in cpg.JOINTS order
            extra[j, 3 * c + 1] = dynamics.damping[dof]
            extra[j, ns + 4 + j] = -1.0
            extra[4 + j, 3 * c + 1] = 1.0
        # One product does it all: y = C [x, z] = [x⁺, (q, q̇, q̈), damping·q̇ − τ_motor, q̇], since
        # every output is linear in the buffer *before* the update (x⁺ = S [x, z]).
        def fused(advance: np.ndarray) -> np.ndarray:
            lift = np.vstack([advance, np.hstack([np.zeros((nz, ns)), np.eye(nz)])])  # [x, z] -> [x⁺, z]
            return np.vstack([advance, gather @ lift, extra @ lift])

        self._fused_step, self._fused_init = fused(step), fused(init)
        self._jd = jd
        # Which measurement drives each filter state (its channel's), for the block filter.
        self._state_meas = np.repeat([meas for _, meas, _ in channels], 3)
        self._pin, self._model, self._data = dynamics._pin, dynamics.model, dynamics.data
        self._timeout = float(sensors.timeout_s)
        # The fused product writes into one preallocated output whose pieces are fixed views, so a
        # streamed update slices nothing: y = [x⁺ | q | q̇ | q̈ | damping·q̇ − τ_motor | q̇ joints].
        self._y = np.empty(self._fused_step.shape[0])
        y, o = self._y, ns + 3 * nv
        self._y_state, self._y_qva = y[:ns], y[ns:o]
        self._y_q, self._y_v, self._y_a = y[ns:ns + nv], y[ns + nv:ns + 2 * nv], y[ns + 2 * nv:o]
        self._y_torque, self._y_vel = y[o:o + 4], y[o + 4:o + 8]
        # the block update's views of the fused matrix, sliced once (the same views, so the same
        # products): the state's own advance, its input, and the outputs' dependence on both
        F = self._fused_step
        self._F_blocks = (F[:ns, :ns], F[:ns, ns:], F[ns:, :ns].T, F[ns:, ns:].T)
        self._blocks: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        #: A block's torque and energy in C (csrc/estimator.c, the same numbers bit for bit) when it was
        #: built and Pinocchio has its batched RNEA.
        self.use_native = native.available() and hasattr(self._pin, "rneaInParallel")
        self._native_blocks: dict[int, dict] = {}
        self.reset()

    def reset(self) -> None:
        self._buf = np.zeros(self._ns + self.n_values)
        self._t: float | None = None
        self._energy = np.zeros(4)
        self._last_power = np.zeros(4)
        self._y[:] = 0.0

    @property
    def last_state(self) -> np.ndarray:
        """(q, q̇, q̈) of the dynamics' DOFs at the last sample, as fed to ``rnea`` (a copy)."""
        return self._y_qva.copy()

    def _fault(self, s: SensorSample) -> SensorFault:
        """The precise complaint about a sample that failed the fast checks."""
        names = ("encoder angles", "motor torques", "IMU")
        for k, name in enumerate(names[: self.n_values // 4]):
            part = s.values[4 * k: 4 * k + 4]
            if not np.all(np.isfinite(part)):
                return SensorFault(f"sensor sample has non-finite {name}: {part!r}")
        return SensorFault(f"sensor sample time is not finite ({s.t!r})")

    def _block_filter(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """(P, W) for the filter states x_k = A^k x_0 + Σ_{j<k} A^(k−1−j) B z_j, k = 0..m−1.

        P (m·ns, ns) stacks A^k. The channels are independent and each state is driven by its own
        channel's one measurement, so the sum is, per state s, a lower-triangular Toeplitz product
        W[s] (m × m) with the impulse response (A^p B)[s, meas(s)]: ns·m² numbers, not the
        (m·ns) × (m·nz) of the dense block-Toeplitz matrix."""
        cache = self._blocks
        if m not in cache:
            ns = self._ns
            A, B = self._fused_step[:ns, :ns], self._fused_step[:ns, ns:]
            sel = np.zeros_like(B)
            sel[np.arange(ns), self._state_meas] = 1.0
            if np.any(B * (1.0 - sel)):
                raise RuntimeError("estimator filter: a state is driven by another channel's measurement")
            powers = [np.eye(ns)]
            for _ in range(m):
                powers.append(A @ powers[-1])
            P = np.vstack(powers[:m])
            impulse = np.array([(powers[p] @ B)[np.arange(ns), self._state_meas] for p in range(m)])  # (m, ns)
            W = np.zeros((ns, m, m))
            for k in range(1, m):
                W[:, k, :k] = impulse[k - 1::-1].T
            cache[m] = (P, W)
        return cache[m]

    def _rnea_block(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics of every sample, (n, nv) each: one call to Pinocchio's batched RNEA (one
        thread, the same numbers as a loop of ``rnea`` bit for bit, half the cost) where it has it."""
        pin = self._pin
        if not hasattr(pin, "rneaInParallel"):
            return np.array([pin.rnea(self._model, self._data, *row) for row in zip(q, v, a, strict=True)])
        out = self._rnea_buffer(len(q))
        pin.rneaInParallel(1, self._pool, q.T, v.T, a.T, out)
        return out.T

    def _rnea_buffer(self, n: int) -> np.ndarray:
        """The batched RNEA's (nv, n) output for blocks of ``n`` (one model copy for its one thread)."""
        if "_pool" not in self.__dict__:
            self._pool, self._rnea_out = self._pin.ModelPool(self._model, 1), {}
        if n not in self._rnea_out:
            self._rnea_out[n] = np.zeros((self._model.nv, n), order="F")
        return self._rnea_out[n]

    def _native_block(self, n: int) -> dict:
        """Buffers (and their pointers, made once) of csrc/estimator.c for blocks of ``n`` samples."""
        if n not in self._native_blocks:
            nv, ns = self._nv, self._ns
            b = {"gaps": np.empty(n), "y": np.empty((n, self._fused_step.shape[0] - ns)), "tau": np.empty((n, 4)),
                 "vel": np.empty((n, 4)), "energy": np.empty((n, 4)), "last_power": np.empty(4),
                 "energy_in": np.empty(4), "dofs": np.asarray(self._jd, np.int32).copy()}
            ptr = native.pointer
            # (the RNEA output is (nv, n) in column order: its transpose is a C-ordered view of it)
            b["args"] = (n, nv, ptr(self._rnea_buffer(n).T), ptr(b["dofs"], native.INTS), ptr(b["y"]),
                         b["y"].shape[1], 3 * nv, ptr(b["gaps"]), ptr(b["last_power"]), ptr(b["energy_in"]),
                         ptr(b["tau"]), ptr(b["vel"]), ptr(b["energy"]))
            self._native_blocks[n] = b
        return self._native_blocks[n]

    @property
    def joint_velocities(self) -> np.ndarray:
        """The filtered q̇ of the four joints at the last sample (rad/s, order cpg.JOINTS)."""
        return self._y_v[self._jd]

    def _time_fault(self, before: float, t: float) -> SensorFault:
        """The complaint about a sample at ``t`` after one at ``before`` that failed the time checks."""
        if not t - before > 0.0:
            return SensorFault(f"sensor time went backwards or repeated ({before} -> {t})")
        return SensorFault(f"sensor gap of {(t - before) * 1e3:.1f} ms exceeds the "
                           f"{self.sensors.timeout_s * 1e3:.0f} ms timeout")

    def update(self, s: SensorSample) -> Estimate:
        vals, t = s.values, s.t
        if vals.shape != (self.n_values,):
            raise SensorFault(f"sensor sample needs {self.n_values} values (q, motor torque"
                              f"{', IMU' if self.n_values == 12 else ''}), got {vals.shape}")
        # z·z is non-finite iff some value is NaN or ±inf (squares cannot cancel), and warns of nothing
        if not (math.isfinite(t) and math.isfinite(vals.dot(vals))):
            raise self._fault(s)
        last = self._t
        if last is not None:
            dt = t - last
            if not 0.0 < dt <= self._timeout:
                raise self._time_fault(last, t)
        buf = self._buf
        buf[self._ns:] = vals  # the sample is accepted: from here on the state changes
        np.matmul(self._fused_init if last is None else self._fused_step, buf, out=self._y)
        buf[:self._ns] = self._y_state
        tau = self._pin.rnea(self._model, self._data, self._y_q, self._y_v, self._y_a)[self._jd]
        tau += self._y_torque
        vel = self._y_vel.copy()
        power = tau * vel
        if last is not None:
            self._energy = self._energy + (power + self._last_power) * (0.5 * dt)
        self._t, self._last_power = t, power
        return Estimate(t, tau, vel, self._energy)

    def _checked_gaps(self, t: np.ndarray, values: np.ndarray, first: bool, out: np.ndarray | None) -> np.ndarray:
        """The block's sample spacings (into ``out`` when given); raises :class:`SensorFault` naming a
        non-finite sample or a bad spacing."""
        # fast path: a sum is finite when every term is (a finite overflow only takes the slow path)
        if not math.isfinite(float(np.add.reduce(values, axis=None)) + float(np.add.reduce(t))):
            bad = ~(np.isfinite(values).all(axis=1) & np.isfinite(t))
            if bad.any():
                i = int(np.argmax(bad))
                raise self._fault(SensorSample(t[i], values[i, :4], values[i, 4:8],
                                               values[i, 8:] if self.n_values == 12 else None))
        if first:
            gaps = t[1:] - t[:-1]
        else:
            gaps = np.empty(len(t)) if out is None else out
            gaps[0] = t[0] - self._t
            np.subtract(t[1:], t[:-1], out=gaps[1:])
        if len(gaps) and not (np.minimum.reduce(gaps) > 0.0 and np.maximum.reduce(gaps) <= self._timeout):
            times = t if first else np.concatenate([[self._t], t])
            k = int(np.argmax((gaps <= 0.0) | (gaps > self._timeout) | np.isnan(gaps)))
            raise self._time_fault(times[k], times[k + 1])
        return gaps

    def update_block(self, t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update` over samples ``values`` (n, n_values) at times ``t`` (n,): the same numbers to
        rounding (≈1e−12 relative; the sums run in another order), at a fraction of the per-sample
        Python cost; the same blocks always give the same numbers bit for bit. Returns τ̂_HRI, q̇ and
        the energy per joint after each sample, (n, 4) each. A faulty sample rejects the whole block,
        state untouched."""
        t, values = np.asarray(t, float), np.asarray(values, float)
        n = len(t)
        if values.shape != (n, self.n_values):
            raise SensorFault(f"sensor block needs shape ({n}, {self.n_values}), got {values.shape}")
        if n == 0:
            return np.empty((0, 4)), np.empty((0, 4)), np.empty((0, 4))
        first = self._t is None
        nb = self._native_block(n) if self.use_native and not first else None
        if nb is not None and t.flags.c_contiguous and values.flags.c_contiguous:  # the checks in C
            gaps, ref = nb["gaps"], native.ref
            if native.LIB.exo_estimator_check(n, self.n_values, ref(t), ref(values), self._t, self._timeout, ref(gaps)):
                self._checked_gaps(t, values, first, gaps)  # finds and names the fault
                raise SensorFault("sensor block rejected")  # (not reached: the lines above name it)
        else:
            gaps = self._checked_gaps(t, values, first, None if nb is None else nb["gaps"])
        buf, ns, nv = self._buf, self._ns, self._nv
        F_xx, F_xz, F_yx_T, F_yz_T = self._F_blocks
        # the filter state before each sample (every row is written below, but a first one's, which reads none)
        states = np.zeros((n, ns)) if first else np.empty((n, ns))
        if first:  # the first sample initializes the filter (positions = measurements)
            buf[ns:] = values[0]
            buf[:ns] = (self._fused_init @ buf)[:ns]
        start = 1 if first else 0
        m = n - start
        if m:
            # The filter is linear and time-invariant: the states before each sample follow from
            # the state before the block and the block's samples in two products (cached per block
            # length), instead of one small product per sample.
            P, W = self._block_filter(m)
            rest = states[start:]
            rest[:] = (P @ buf[:ns]).reshape(m, ns)
            rest += np.matmul(W, values[start:, self._state_meas].T[:, :, None])[:, :, 0].T
            buf[:ns] = F_xx @ states[-1] + F_xz @ values[-1]
        # every output is linear in [state before, sample]: y = F_x x + F_z z (F_init for a first one)
        out = states @ F_yx_T if nb is None else np.matmul(states, F_yx_T, out=nb["y"])
        out += values @ F_yz_T
        if first:
            out[0] = self._fused_init[ns:, ns:] @ values[0]
        qva = out[:, :3 * nv]
        if nb is not None:  # the lines below in C
            self._rnea_block(out[:, :nv], out[:, nv:2 * nv], out[:, 2 * nv:3 * nv])
            nb["last_power"][:], nb["energy_in"][:] = self._last_power, self._energy
            native.LIB.exo_estimator_energy(*nb["args"])
            self._t, self._last_power = float(t[-1]), nb["last_power"].copy()
            self._y_qva[:] = qva[-1]
            self._energy = nb["energy_in"].copy()
            return nb["tau"].copy(), nb["vel"].copy(), nb["energy"].copy()
        tau = self._rnea_block(out[:, :nv], out[:, nv:2 * nv], out[:, 2 * nv:3 * nv])[:, self._jd] \
            + out[:, 3 * nv:3 * nv + 4]
        vel = out[:, 3 * nv + 4:3 * nv + 8]
        power = tau * vel
        if first:  # update() integrates nothing on the first sample: the block starts after it
            energy = np.empty_like(power)
            energy[0] = self._energy
            energy[1:] = continue_energy(power[1:], power[0], self._energy, gaps)
        else:
            energy = continue_energy(power, self._last_power, self._energy, gaps)
        self._t, self._last_power = float(t[-1]), power[-1]
        self._y_qva[:] = qva[-1]  # what last_state and joint_velocities read
        self._energy = energy[-1].copy()
        return tau, vel, energy
