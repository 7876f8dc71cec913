"""The plant's inner loop compiled (``csrc/plant.c``): the simulated user (configured by
:class:`~exo_hri_bench.user.interacting.InteractingUser`, which documents the behaviour) and MuJoCo for
one agent period per call. This is the one implementation; its Python statement, the tests' oracle
(tests/oracle/plant.py), steps :class:`~exo_hri_bench.simulator.device.SimulatedExo` and agrees with
it bit for bit.

The library (:mod:`exo_hri_bench.native`) calls MuJoCo through the function addresses of the
``libmujoco`` the bindings loaded, so it needs no MuJoCo headers and cannot pick up another MuJoCo
version.
"""

from __future__ import annotations

import ctypes

import numpy as np

from exo_hri_bench import native
from exo_hri_bench.model.physics import EXO_OF_SPANNED, HUMAN_SPANNED
from exo_hri_bench.native import DOUBLES as _D
from exo_hri_bench.native import INTS as _I
from exo_hri_bench.native import pointer as _ptr
from exo_hri_bench.user.interacting import check_step_counts
from exo_hri_bench.user.redundancy import bounded_least_squares

#: Capacities of the C structs, as csrc/limits.h defines them.
MAX_MUSCLES, JOINTS, MOTORS, MAX_PROBES, MAX_CUFFS = (native.limit(n) for n in ("max_muscles", "joints", "motors",
                                                                             "max_probes", "max_cuffs"))
_FALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, _D, _D, ctypes.c_double, ctypes.c_int, _D)


#: ``exo_plant`` of csrc/plant.c, built from the table C states (csrc/reflect.h).
_Plant = native.structure("plant")


@_FALLBACK
def _scipy_fallback(a_ptr, b_ptr, reg, n, out_ptr):
    """The active set ran out of rounds: scipy's bvls solves the problem."""
    A = np.ctypeslib.as_array(a_ptr, shape=(3 * n,)).reshape(3, n).copy()
    b = np.ctypeslib.as_array(b_ptr, shape=(3,)).copy()
    out = np.ctypeslib.as_array(out_ptr, shape=(n,))
    out[:] = bounded_least_squares(A, b, reg)
    return 0


class CompiledPlant:
    """The user of a :class:`~exo_hri_bench.control.episode.Episode` and MuJoCo's stepping, in C.

    Holds preallocated buffers for blocks of up to ``n_max`` samples; :meth:`run` returns views of
    them, valid until the next call."""

    def __init__(self, physics, device, user, n_max: int, probes: tuple[str, ...]) -> None:
        if not native.available():
            raise RuntimeError(native.WHY_NOT)
        lib, libmujoco = native.LIB, native.libmujoco()
        self._run = lib.exo_plant_run
        self._run.argtypes = [ctypes.POINTER(_Plant), ctypes.c_int, ctypes.c_int, ctypes.c_double]
        self._run.restype = ctypes.c_int
        m, d = physics.model.ptr, physics.data.ptr
        idx = physics.indices
        if idx.cuff_jac is None:
            raise RuntimeError("the compiled plant needs MuJoCo's sparse tendon Jacobian (MuJoCo >= 3.3)")
        n_mus = len(idx.muscles)
        if n_mus > MAX_MUSCLES or len(probes) > MAX_PROBES or len(idx.cuffs) > MAX_CUFFS:
            raise ValueError(f"compiled plant: at most {MAX_MUSCLES} muscles, {MAX_CUFFS} cuffs and {MAX_PROBES} "
                             "probes")
        self.physics, self.user, self.n_max, self.probes = physics, user, n_max, tuple(probes)
        p = self._p = _Plant()
        self._ref = ctypes.byref(p)
        p.mj_step = ctypes.cast(libmujoco.mj_step, ctypes.c_void_p).value
        p.muscle_gain = ctypes.cast(libmujoco.mju_muscleGain, ctypes.c_void_p).value
        p.fallback = ctypes.cast(_scipy_fallback, ctypes.c_void_p).value  # (the module keeps the callback alive)
        p.m, p.d = m._address, d._address
        for name in ("qpos", "qvel", "ctrl", "qacc", "ten_length", "ten_velocity", "ten_J", "actuator_length",
                     "actuator_velocity", "actuator_moment"):
            setattr(p, name, _ptr(getattr(d, name)))
        for name in ("moment_rownnz", "moment_rowadr", "moment_colind"):
            setattr(p, name, _ptr(getattr(d, name), _I))
        p.nv, p.steps_per_sample = m.nv, device.steps_per_sample
        warnings = d.warning.number  # a strided int view into mjData's warning structs
        p.warnings = ctypes.cast(warnings.__array_interface__["data"][0], _I)
        p.n_warnings, p.warnings_stride = len(warnings), warnings.strides[0] // warnings.itemsize
        self._keep_warnings = warnings
        #: Whether the last :meth:`run` raised a MuJoCo warning or left a non-finite acceleration.
        self.diverged = False
        p.motors[:] = [int(a) for a in idx.motors]
        p.human_dof[:] = [int(j) for j in idx.human_dof]
        # what each sample reads: the quantities SimulatedExo.block_samples states in Python
        p.exo_qpos[:], p.exo_dof[:] = idx.exo_qpos.tolist(), idx.exo_dof.tolist()
        servo = device.servo_law
        for j in range(MOTORS):
            p.servo_gain[j] = servo["gain"][j]
            p.servo_bias[j][:] = servo["bias"][j].tolist()
            p.servo_limit[j][:] = servo["limit"][j].tolist()
            p.ctrl_range[j][:] = servo["ctrl_range"][j].tolist()
        p.has_root = int(device.root_joints is not None)
        if device.root_joints is not None:
            qadr, vadr = device.root_joints
            p.root_qpos, p.root_dof[:] = int(qadr[2]), [int(vadr[2]), int(vadr[0]), int(vadr[1])]
        p.n_cuffs = len(idx.cuffs)
        for c, t in enumerate(idx.cuffs):
            p.cuffs[c], p.cuff_stiffness[c], p.cuff_damping[c] = int(t), idx.cuff_stiffness[c], idx.cuff_damping[c]
            p.cuff_jac[c][:] = [int(a) for a in idx.cuff_jac[c]]
        solver = user.solver
        p.n_muscles = n_mus
        left = set(solver.legs[0].tolist())
        for i, a in enumerate(idx.muscles):
            lr, acc0, prm, f0 = solver.muscle_curves[i]
            p.muscles[i], p.leg[i] = int(a), 0 if i in left else 1
            p.lengthrange[i][:] = lr.tolist()
            p.acc0[i], p.f0[i] = acc0, f0
            p.prm[i][:] = prm.tolist()
        p.acting[:] = user.acting_joints.tolist()
        c = user.config
        p.effort_nm, p.velocity_scale, p.effort_weight = c.effort_nm, c.velocity_scale_rad_s, solver.effort_weight
        p.band, p.dt = user.band, user.dt
        # C divides by some of these and sizes buffers by others: the same check as the Python user's
        for name, value in check_step_counts(user.step_counts(), "compiled plant").items():
            setattr(p, name, value)
        p.fatigue_on = int(c.fatigue is not None)
        if c.fatigue is not None:
            f = c.fatigue
            if max(f.develop_gain, f.relax_gain) * user.dt >= 1.0:  # as MuscleFatigue.step refuses
                raise ValueError(f"fatigue gains of {f.develop_gain} /s are too high for dt = {user.dt} s")
            p.fatigue_rate, p.recovery_rate, p.rest_recovery = f.fatigue_rate, f.recovery_rate, f.rest_recovery_factor
            p.develop_gain, p.relax_gain = f.develop_gain, f.relax_gain
        counts = user.step_counts()
        self._seen = np.empty(counts["perception"] + 1)
        self._queue = np.empty((counts["neural"] + 1, n_mus))
        p.seen, p.queue = _ptr(self._seen), _ptr(self._queue)
        # per-call inputs and outputs
        self.targets, self.omega = np.empty((n_max, MOTORS)), np.empty(n_max)
        # the gait's motion as the user feels it: each target's change over the sensor period
        p.sample_dt = device.sensors.config.dt
        p.spanned_human[:], p.spanned_exo[:] = HUMAN_SPANNED.tolist(), EXO_OF_SPANNED.tolist()
        self.out = {"true": np.empty((n_max, 12 if p.has_root else 8)), "truth": np.empty((n_max, MOTORS)),
                    "v": np.empty((n_max, MOTORS)), "qvel": np.empty((n_max, m.nv)), "pushing": np.empty(n_max)}
        p.targets, p.omega = _ptr(self.targets), _ptr(self.omega)
        for name, arr in self.out.items():
            setattr(p, "out_" + name, _ptr(arr))
        self.probe_out = {}
        self._views: dict[int, dict] = {}
        self._row = 0
        p.n_probes = len(self.probes)
        for q, name in enumerate(self.probes):
            src = getattr(d, name)
            self.probe_out[name] = np.empty((n_max, src.size))
            p.probe_src[q], p.probe_size[q], p.probe_out[q] = _ptr(src), src.size, _ptr(self.probe_out[name])

    def _point_outputs(self, row: int) -> None:
        """Point C's output pointers at row ``row`` of every output buffer."""
        p = self._p
        for name, arr in self.out.items():
            setattr(p, "out_" + name, _ptr(arr[row:]))
        for q, name in enumerate(self.probes):
            p.probe_out[q] = _ptr(self.probe_out[name][row:])
        self._row = row

    def reset(self, last_targets: np.ndarray) -> None:
        """Take the user's state right after :meth:`InteractingUser.reset` (which drew its pulse clock
        from the episode's generator), the solver's capacity and the joint targets in force."""
        u, p = self.user, self._p
        p.prev_target[:] = [float(x) for x in last_targets]
        p.k, p.next_pulse, p.pulse_left, p.direction = 0, u.first_pulse_step, 0, 0.0
        self._seen[:] = u.omega0
        self._queue[:] = 0.0
        p.seen_head = p.queue_head = 0
        p.excitation[:] = [0.0] * MAX_MUSCLES
        p.desired_torque[:] = [0.0] * JOINTS
        p.warm[:] = [0] * MAX_MUSCLES
        p.capacity[: len(u.solver.capacity)] = u.solver.capacity.tolist()
        p.max_rounds = u.solver.max_rounds
        if u.fatigue is not None:  # C integrates MuscleFatigue's own (fresh) arrays in place
            f = u.fatigue
            p.fat_active, p.fat_resting, p.fat_fatigued = _ptr(f.active), _ptr(f.resting), _ptr(f.fatigued)

    @property
    def pushing(self) -> float:
        """+1 assisting, −1 resisting, 0 relaxed, after the last step."""
        p = self._p
        return p.direction if p.pulse_left > 0 else 0.0

    @property
    def fallbacks(self) -> int:
        """How many solves the active set could not finish (scipy solved them)."""
        return int(self._p.fallbacks)

    def set_band(self, band: float) -> None:
        """The user's band (rad/s) the C user reads from now on."""
        self._p.band = band

    def time_physics(self, on: bool) -> None:
        """Start (from 0) or stop accumulating the wall time inside ``mj_step`` (``bench env``)."""
        self._p.timed, self._p.physics_wall_s = int(on), 0.0

    @property
    def physics_wall_s(self) -> float:
        """Wall time inside ``mj_step`` since :meth:`time_physics` started it (s)."""
        return float(self._p.physics_wall_s)

    def run(self, targets: np.ndarray, omega: np.ndarray, omega_desired: float | None, row: int = 0) -> dict:
        """``len(omega)`` sensor periods with joint ``targets`` (n, 4) and the cadence ``omega`` the
        user perceives; ``omega_desired`` ``None`` for the relaxed warm-up user. The samples go to the
        output buffers' rows ``row`` … ``row + n − 1``: a period run one sample at a time (``row`` 0, 1,
        …; a networked device's lockstep) leaves the same buffers as the period in one call."""
        n = len(omega)
        if not (0 <= row and row + n <= self.n_max):
            raise ValueError(f"rows {row}..{row + n - 1} exceed the compiled plant's {self.n_max}")
        if row != self._row:
            self._point_outputs(row)
        if self.physics.data.ptr._address != self._p.d:  # C would write into freed memory
            raise RuntimeError("the physics was rebuilt after this plant was made: make a new Episode")
        self.targets[:n], self.omega[:n] = targets, omega
        relaxed = omega_desired is None
        self.diverged = bool(self._run(self._ref, n, int(relaxed), 0.0 if relaxed else float(omega_desired)))
        if row:
            return {name: arr[row:row + n] for name, arr in self.out.items()} | {
                "probes": {name: arr[row:row + n] for name, arr in self.probe_out.items()}}
        if n not in self._views:  # the buffers' first n rows, made once per block length
            self._views[n] = {name: arr[:n] for name, arr in self.out.items()} | {
                "probes": {name: arr[:n] for name, arr in self.probe_out.items()}}
        return self._views[n]
