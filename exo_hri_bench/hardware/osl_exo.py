"""The exo over opensourceleg actuators: an :class:`~exo_hri_bench.device.protocol.ExoDevice` whose four
joints are SDK actuator objects in position mode.

Each period: :meth:`OslExo.write` sends the four targets, each as ``set_output_position(zero_rad +
direction · q)``; the period's wait (``pace``: a deadline on hardware, nothing on simulated
actuators) passes; every actuator's ``update()`` reads its drive; :meth:`read` gives q = direction ·
(output_position − zero_rad) and τ = direction · motor_current · NM_PER_AMP · gear_ratio (the class's
own motor constants). With a :class:`~exo_hri_bench.device.supervisor.SafetySupervisor` the bridge
arms it on the posture it reads at start and every target passes through it (clipped to the
position range and rate, held on a fault or a silent controller); without one, a target that is not
four finite numbers is refused whole and nothing moves — for use behind a supervisor, as
``validate``'s endpoint is.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from exo_hri_bench.device.protocol import DeviceError, exchange_by_sample
from exo_hri_bench.device.supervisor import SafetySupervisor
from exo_hri_bench.estimation.sensors import SensorSample
from exo_hri_bench.hardware.bridge_file import BridgeSpec


def deadline_pace(dt: float, clock: Callable[[], float] = time.monotonic,
                  sleep: Callable[[float], None] = time.sleep) -> Callable[[], None]:
    """A period's wait on hardware: sleep until the next multiple of ``dt`` since the first call (a
    period already late starts the next at once and is counted in ``pace.late``)."""
    state = {"next": None}

    def pace() -> None:
        now = clock()
        if state["next"] is None:
            state["next"] = now
        state["next"] += dt
        wait = state["next"] - now
        if wait > 0:
            sleep(wait)
        else:
            pace.late += 1
            state["next"] = now
    pace.late = 0
    return pace


class OslExo:
    """Four opensourceleg actuators (by joint name, as :func:`~exo_hri_bench.hardware.bridge_file.build_actuators`
    makes them) as one exo. ``supervisor``: the limits every target passes (``None``: only behind
    one). ``clock`` stamps samples (s); ``pace`` is the wait between writing a period's targets and
    reading its sample."""

    def __init__(self, actuators: dict, spec: BridgeSpec, supervisor: SafetySupervisor | None = None, *,
                 clock: Callable[[], float] = time.monotonic, pace: Callable[[], None] | None = None,
                 n_values: int = 8) -> None:
        names = [j.joint for j in spec.joints]
        if set(actuators) != set(names):
            raise ValueError(f"OslExo needs one actuator per joint {names} (got {sorted(actuators)})")
        self.spec = spec
        self._actuators = [actuators[n] for n in names]
        self._sign = np.array([j.direction for j in spec.joints], float)
        self._zero = np.array([j.zero_rad for j in spec.joints], float)
        # τ per unit of motor_current: the class's torque constant, the unit, the gear, the mounting
        self._torque_per_unit = np.array([j.direction * j.amps_per_unit * a.MOTOR_CONSTANTS.NM_PER_AMP * j.gear_ratio
                                          for j, a in zip(spec.joints, self._actuators, strict=True)])
        self._setters = [a.set_output_position for a in self._actuators]
        self.supervisor = supervisor
        self._clock, self._pace = clock, pace
        self.n_values = n_values
        self._started = False
        self._fresh: np.ndarray | None = None  # the velocities of a sample no write has used yet
        self._sample: SensorSample | None = None
        self._q, self._v, self._current = np.empty(4), np.empty(4), np.empty(4)
        #: Commands refused (no supervisor: not four finite numbers), periods read, and periods whose
        #: readings were not finite, since construction.
        self.counts = {"refused": 0, "periods": 0, "bad_readings": 0}

    @classmethod
    def from_file(cls, path, supervisor: SafetySupervisor | None = None, *, offline: bool = False,
                  paced: bool = True) -> OslExo:
        """The exo a bridge file describes: its SDK actuators built (``offline``: the SDK's offline
        mode), each period paced to the file's rate by :func:`deadline_pace` unless ``paced`` is
        false. Not started: use it as a context manager (``with OslExo.from_file(...) as exo``), which
        stops every actuator however the block ends."""
        from exo_hri_bench.hardware.bridge_file import build_actuators, load_bridge

        spec = load_bridge(path)
        return cls(build_actuators(spec, offline=offline), spec, supervisor,
                   pace=deadline_pace(spec.dt) if paced else None)

    @property
    def rate_hz(self) -> float:
        return self.spec.rate_hz

    @property
    def actuators(self) -> list:
        """The SDK objects, order joints.JOINTS."""
        return list(self._actuators)

    # ------------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start every actuator, enter position mode, set the bridge file's position gains, read
        the posture and (with a supervisor) arm it there. If any step fails, the actuators already
        started are stopped before the error propagates."""
        from opensourceleg.actuators.base import CONTROL_MODES

        started = []
        try:
            for a, j in zip(self._actuators, self.spec.joints, strict=True):
                a.start()
                started.append(a)
                a.set_control_mode(CONTROL_MODES.POSITION)
                if j.position_gains is not None:
                    a.set_position_gains(*j.position_gains)
            self._setters = [a.set_output_position for a in self._actuators]  # the mode's methods, bound now
            self.update()
            if self._sample is None:
                raise DeviceError("the actuators' first readings are not finite: not armed")
            if self.supervisor is not None:
                self.supervisor.configure()
                self.supervisor.activate(self._sample.q.copy())
        except Exception:
            for a in started:
                try:
                    a.stop()
                except Exception:  # noqa: BLE001 — stopping the rest matters more than this error
                    pass
            raise
        self._started = True

    def stop(self) -> None:
        """Stop every actuator (all are tried; the first error is raised after)."""
        first = None
        for a in self._actuators:
            try:
                a.stop()
            except Exception as exc:  # noqa: BLE001
                first = first or exc
        self._started = False
        if first is not None:
            raise first

    def __enter__(self) -> OslExo:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------------------ ExoDevice
    def now(self) -> float:
        return self._clock()

    def write(self, joint_targets: np.ndarray) -> None:
        """Command the four joints (rad, order joints.JOINTS) through the supervisor (which may clip
        or hold them); without one, refused as a whole (:class:`DeviceError`) unless four finite
        numbers."""
        if not self._started:
            raise DeviceError("OslExo.write before start(): the actuators are not in position mode")
        if self.supervisor is not None:
            fresh = self._fresh is not None
            target = self.supervisor.step(self.now(), self._sample.q if fresh else None, self._fresh,
                                          np.asarray(joint_targets, dtype=float))
            self._fresh = None
            if target is None:
                return
        else:
            target = np.asarray(joint_targets, dtype=float)
            if target.shape != (4,) or not np.all(np.isfinite(target)):
                self.counts["refused"] += 1
                order = [j.joint for j in self.spec.joints]
                raise DeviceError(f"joint targets must be 4 finite angles (rad), order {order}; got "
                                  f"{joint_targets!r}: nothing was commanded")
        motor = self._zero + self._sign * target
        for setter, value in zip(self._setters, motor.tolist(), strict=True):
            setter(value)

    def update(self) -> None:
        """Read every actuator (``update()``) and stamp the sample. A reading that is not finite (an
        encoder or current sensor gone bad) is not a sample: the last one stays, ``bad_readings``
        counts it, and the supervisor's watchdog holds the exo after its periods without one."""
        q, v, cur = self._q, self._v, self._current
        for i, a in enumerate(self._actuators):
            a.update()
            q[i] = a.output_position
            v[i] = a.output_velocity
            cur[i] = a.motor_current
        self.counts["periods"] += 1
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(cur))):
            self.counts["bad_readings"] += 1
            self._fresh = None
            return
        values = np.empty(self.n_values)
        values[:4] = self._sign * (q - self._zero)
        values[4:8] = self._torque_per_unit * cur
        if self.n_values > 8:
            values[8:] = self.extra_values()
        sample = SensorSample.__new__(SensorSample)
        sample.t, sample.values = float(self._clock()), values
        self._sample = sample
        self._fresh = self._sign * v

    def extra_values(self) -> np.ndarray:
        """The readings past the joints' eight (the hip module's IMU) when ``n_values`` is 12: a
        device with an IMU overrides this."""
        raise DeviceError("this OslExo has no IMU: n_values must be 8")

    def read(self) -> SensorSample:
        if self._sample is None:
            raise DeviceError("OslExo.read before the first update(): no sample has been read yet")
        return self._sample

    def period(self) -> None:
        """The wait of one period, then :meth:`update`."""
        if self._pace is not None:
            self._pace()
        self.update()

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return exchange_by_sample(self, joint_targets, self.period)
