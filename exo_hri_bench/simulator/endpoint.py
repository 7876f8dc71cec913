"""The device side of a networked exo, emulated: the wire protocol in front, the safety supervisor and
the simulated Indego with its wearer behind — what ``exo-hri-bench device serve`` runs, and what the
in-process link of :mod:`exo_hri_bench.device.network` talks to.

One period (:meth:`DeviceEndpoint.tick`, 5 ms at 200 Hz) takes the freshest valid command that
arrived since the last one, lets the supervisor make it safe (or hold, or fault), runs the plant one
sensor period with the result, and answers with a SENSOR packet. Commands are checked twice before the
supervisor sees them: by the wire (:class:`~exo_hri_bench.device.wire.Receiver`: tag, session,
sequence) and for staleness — a command that answers a sample taken more than ``stale_s`` (20 ms)
before the period it would act in is dropped and counted, since it was computed from a world that is
gone. Nothing a packet holds can raise out of :meth:`handle`.

The supervisor sees the drives' own encoder state (noise-free: a drive reads its encoder directly),
the host sees the sensor model's readings.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict

import numpy as np

from exo_hri_bench.device import wire
from exo_hri_bench.device.supervisor import STATES, SafetyLimits, SafetySupervisor, State, fault_byte
from exo_hri_bench.simulator.device import PhysicsDiverged, SimulatedDevice

#: Commands older than this (s) when they would act are stale (the issue's 20 ms).
STALE_S = 0.020
_REMEMBERED_SAMPLES = 256  # sample times kept for the staleness check (1.3 s at 200 Hz)
_REMEMBERED_NONCES = 4096  # HELLO nonces kept against replay
_REMEMBERED_SESSIONS = 8  # ended sessions' keys kept to name their late packets old_session
_COUNTS = ("stale", "unsupported_mode", "refused_operation", "no_session", "periods_without_command", "ticks",
           "busy_hello", "periods_without_world")


class DeviceEndpoint:
    """The emulated Indego behind the wire: one session at a time, keyed by ``psk``.

    ``lockstep``: a period runs on each CONTROL ADVANCE (deterministic; tests assert exact equality);
    otherwise the server's clock calls :meth:`tick` (realtime) and ADVANCE is refused.

    Sessions: a HELLO opens a new session (a fresh key; the last one's packets are then
    ``old_session``) unless the device is ACTIVE — a second host cannot take over a walking exo; the
    first host deactivates or stops, or the watchdog holds the exo when it goes silent, and only then
    may another connect (``busy_hello`` counts the refusals). A HELLO is fresh if its nonce was not
    seen before. The rejection counters and ``counts`` are the server's lifetime totals; the
    lost-command count a packet carries is its session's."""

    #: The session packets this device accepts.
    RECEIVES = (wire.COMMAND, wire.CONTROL, wire.WORLD, wire.EPISODE)

    def __init__(self, device: SimulatedDevice, limits: SafetyLimits, psk: bytes, *, lockstep: bool = True,
                 stale_s: float = STALE_S, nonce=os.urandom, intent=None) -> None:
        wire.check_key(psk)
        if not (isinstance(stale_s, float | int) and 0 < stale_s < 1.0):
            raise ValueError(f"stale_s must lie in (0, 1) s (got {stale_s!r})")
        self.device, self.psk, self.lockstep, self.stale_s = device, bytes(psk), bool(lockstep), float(stale_s)
        #: The simulated wearer's own desired frequency, ``intent(seconds since the episode began)`` (rad/s,
        #: or ``None`` while relaxed): with it the ground truth stays on the emulator, and a WORLD
        #: without a desired frequency means "the wearer's own". Without it a WORLD's is used.
        self.intent = intent
        self._episode_t0 = device.now()
        self.supervisor = SafetySupervisor(limits, device.dt)
        self._nonce = nonce
        self._hello = wire.Receiver(self.psk, 0, (wire.HELLO,), ordered=False)
        self._nonces: OrderedDict[bytes, None] = OrderedDict()
        self._rx: wire.Receiver | None = None
        self._ended: OrderedDict[int, bytes] = OrderedDict()  # ended sessions' keys
        self._ended_rejected = dict.fromkeys(wire.REJECTIONS, 0)  # what their receivers counted
        self._session_lost = 0  # periods without a command in this session
        self.session, self._key = 0, b""
        self._sequence = 0  # of the packets this side sends, over all sessions
        self.counts = dict.fromkeys(_COUNTS, 0)
        #: Called after every period with (time, command received or None, target applied, readings).
        self.on_tick = None
        self._physics = device.physics
        self._world: tuple[float, float | None, float] | None = None  # last cadence, desired, belt
        self.new_episode()

    # ---------------------------------------------------------------------------- the episode
    def new_episode(self) -> None:
        """The simulated world was reset: forget the samples and the pending command."""
        self._pending: wire.CommandPacket | None = None
        self._sample_times: OrderedDict[int, float] = OrderedDict()
        self._last_sample = (0.0, np.zeros(12))
        self.last_command_seen = 0
        self.diverged: str | None = None

    # ------------------------------------------------------------------------------- packets
    def handle(self, data: bytes) -> list[bytes]:
        """One datagram from the host: the packets to send back (a WELCOME, a STATUS, or in lockstep
        the period's SENSOR). Bad packets are counted and answered with nothing."""
        kind = data[6] if isinstance(data, bytes | bytearray) and len(data) > 6 else None
        if kind == wire.HELLO:
            got = self._hello.receive(data)
            if got is None:
                return []
            nonce = got[1][0]
            if nonce in self._nonces:
                self._hello.rejected["replayed"] += 1
                return []
            self._nonces[nonce] = None
            if len(self._nonces) > _REMEMBERED_NONCES:
                self._nonces.popitem(last=False)
            if self.supervisor.state is State.ACTIVE:
                self.counts["busy_hello"] += 1  # another host's session is walking the exo
                return []
            return [self._welcome(nonce)]
        if self._rx is None:
            self.counts["no_session"] += 1
            return []
        got = self._rx.receive(data)
        if got is None:
            return []
        return self._session_packet(*got)

    def _session_packet(self, header: wire.Header, body) -> list[bytes]:
        """An authenticated packet of the session: what to send back."""
        if header.kind == wire.COMMAND:
            self._command(body)
            return []
        if header.kind == wire.WORLD:
            if len(body.omega) > self.device.plant.n_max:
                self.counts["refused_operation"] += 1
                return []
            desired = body.omega_desired
            if desired is None and self.intent is not None:
                desired = self.intent(self.device.now() - self._episode_t0)
            self._world = (body.omega[-1], desired, body.belt_speed)
            self.device.drive(np.array(body.omega), desired, body.belt_speed)
            return []
        if header.kind == wire.EPISODE:
            self.device.begin_episode(np.array(body.q), np.array(body.v), body.omega,
                                      np.random.default_rng(body.seed))
            self._episode_t0 = self.device.now()
            self.supervisor.stop()
            self.new_episode()
            return [self._status()]
        return self._control(body)

    def _welcome(self, client_nonce: bytes) -> bytes:
        server_nonce = bytes(self._nonce(wire.NONCE_BYTES))
        if self._rx is not None:
            self._ended[self.session] = self._key
            if len(self._ended) > _REMEMBERED_SESSIONS:
                self._ended.popitem(last=False)
            for reason, n in self._rx.rejected.items():
                self._ended_rejected[reason] += n
        self.session += 1
        self._key = wire.session_key(self.psk, client_nonce, server_nonce, self.session)
        self._rx = wire.Receiver(self._key, self.session, self.RECEIVES, previous=self._ended)
        self._pending = None
        self._session_lost = 0
        self._sequence += 1
        return wire.encode(wire.WELCOME, self.session, self._sequence, self.device.now(),
                           (client_nonce, server_nonce), self.psk)

    def _command(self, cmd: wire.CommandPacket) -> None:
        if cmd.mode != wire.MODE_POSITION:
            self.counts["unsupported_mode"] += 1  # the split mode's 200 Hz loop is not on this device
            return
        taken = self.sample_time(cmd.answers)
        if taken is None or self.device.now() - taken > self.stale_s + 1e-12:
            self.counts["stale"] += 1
            return
        if self._pending is None or cmd.answers >= self._pending.answers:
            self._pending = cmd
        self.last_command_seen = self._rx.last_sequence[wire.COMMAND]

    def _control(self, body: wire.ControlPacket) -> list[bytes]:
        op, sup = body.operation, self.supervisor
        try:
            if op == wire.ADVANCE:
                if not self.lockstep:
                    raise RuntimeError("ADVANCE on a realtime device")
                packet = self.tick()
                return [] if packet is None else [packet]
            if op == wire.CONFIGURE:
                sup.configure()
            elif op == wire.ACTIVATE:
                sup.activate(self._physics.exo_joint_angles())
                self._pending = None
            elif op == wire.DEACTIVATE:
                sup.deactivate()
            elif op == wire.STOP:
                sup.stop()
                self.new_episode()
            elif op == wire.CLEAR_FAULT:
                sup.clear_fault()
            elif op != wire.STATUS_REQUEST:
                raise RuntimeError(f"unknown operation {op}")
        except (RuntimeError, ValueError):
            self.counts["refused_operation"] += 1
            return [self._status(refused=True)]
        return [self._status()]

    # -------------------------------------------------------------------------------- periods
    def tick(self) -> bytes | None:
        """One period: the supervisor's target from the freshest command, the plant one sensor period,
        the SENSOR packet. ``None`` before a session or before any WORLD told the simulated wearer a
        cadence (no period runs; counted); once the physics diverged, a STATUS reporting the latched
        FAULT (``physics_diverged``) and no period."""
        if self._rx is None:
            return None
        if self.diverged is not None:
            return self._status()
        dev, sup = self.device, self.supervisor
        if dev.periods_left == 0:  # no WORLD for this period: the wearer keeps the cadence they felt last
            if self._world is None:
                self.counts["periods_without_world"] += 1
                return None
            omega, desired, belt = self._world
            dev.drive(np.array([omega]), desired, belt)
        t = dev.now()
        cmd, self._pending = self._pending, None
        if cmd is None and sup.state is State.ACTIVE:
            self.counts["periods_without_command"] += 1
            self._session_lost += 1
        target = sup.step(t, self._physics.exo_joint_angles(), self._physics.exo_joint_velocities(),
                          None if cmd is None else np.array(cmd.targets))
        if target is None:  # not armed: the drives keep the targets in force
            target = self._physics.data.ctrl[self._physics.indices.motors].copy()
        try:
            t_s, values = dev.step_sample(target)
        except PhysicsDiverged as exc:
            self.diverged = str(exc)
            sup.fault(t, "physics_diverged")
            return self._status()
        self.counts["ticks"] += 1
        self._sequence += 1
        self._remember(self._sequence, t_s)
        self._last_sample = (t_s, values)
        if self.on_tick is not None:
            self.on_tick(t_s, cmd, target, values)
        return self._packet(wire.SENSOR)

    def host_silent(self) -> bytes | None:
        """The host has sent nothing authenticated for too long (the server's wall-clock silence
        limit): an ACTIVE exo latches HOLD at once, without running a period (in lockstep the device
        waits for its host; it never advances on its own). The STATUS to send, or ``None``."""
        if self._rx is None or self.supervisor.state is not State.ACTIVE:
            return None
        self.supervisor.hold(self.device.now(), "watchdog_command")
        return self._status()

    def _status(self, refused: bool = False) -> bytes:
        """A STATUS: the state now (and whether the operation it answers was refused). A command may
        answer it as it answers a sample (the first command after ACTIVATE has no sample to answer)."""
        self._sequence += 1
        self._remember(self._sequence, self.device.now())
        return self._packet(wire.STATUS, refused)

    def _remember(self, sequence: int, t: float) -> None:
        self._sample_times[sequence] = t
        if len(self._sample_times) > _REMEMBERED_SAMPLES:
            self._sample_times.popitem(last=False)

    def sample_time(self, sequence: int) -> float | None:
        """The device time of the sample (or STATUS) sent with ``sequence``, while remembered."""
        return self._sample_times.get(sequence)

    @property
    def accepted(self) -> int:
        """Authenticated packets accepted so far (handshakes and session packets)."""
        return self._hello.accepted + (self._rx.accepted if self._rx is not None else 0)

    @property
    def has_world(self) -> bool:
        """Whether a WORLD has told the simulated wearer a cadence yet."""
        return self._world is not None or self.device.periods_left > 0

    def _packet(self, kind: int, refused: bool = False) -> bytes:
        t_s, v = self._last_sample
        imu = tuple(v[8:12]) if len(v) >= 12 else (math.nan,) * 4
        body = wire.SensorPacket(t_s, self.last_command_seen, STATES.index(self.supervisor.state),
                                 fault_byte(self.supervisor.fault_code), self._session_lost,
                                 tuple(v[:4]), tuple(v[4:8]), imu)
        fields = wire.sensor_body(body) if kind == wire.SENSOR else wire.status_body(body, refused)
        return wire.encode(kind, self.session, self._sequence, self.device.now(), fields, self._key)

    def status(self) -> dict:
        """The supervisor's status, the wire's rejections and the endpoint's counters."""
        rejected = {k: v + self._ended_rejected[k] for k, v in self._hello.rejected.items()}
        if self._rx is not None:
            rejected = {k: v + self._rx.rejected[k] for k, v in rejected.items()}
        return {**self.supervisor.status(), "session": self.session, "rejected": rejected, **self.counts,
                "diverged": self.diverged}


def device_limits(device: SimulatedDevice, icpg=None) -> SafetyLimits:
    """The supervisor's limits for a simulated Indego: the drives' servo law and the iCPG's gait
    (:func:`~exo_hri_bench.device.supervisor.gait_speed_limits`, margin 1.5)."""
    from exo_hri_bench.device.supervisor import gait_speed_limits
    from exo_hri_bench.icpg.cpg import ICPGParams

    return SafetyLimits.from_servo_law(device.servo_law, gait_speed_limits(icpg or ICPGParams()))
