"""The host side of a networked exo (:class:`NetworkExo`), its transports, and the UDP server that puts
a device side (an object with ``handle``, ``tick``, ``status``: the emulator's
:class:`~exo_hri_bench.simulator.endpoint.DeviceEndpoint`) on a port (``exo-hri-bench device serve``).

:class:`NetworkExo` is an :class:`~exo_hri_bench.device.protocol.ExoDevice` and a managed device
(``configure``, ``activate``, ``deactivate``, ``stop``, ``clear_fault``, ``status``, as
ros2_control's hardware components have them): the controller that drives the simulator drives it
unchanged. Each period it sends one COMMAND (answering the newest sample it holds) and takes the
samples that arrive; a lost or late sample is simply missing from what ``exchange`` returns — the
estimator sees only fresh samples, in order, never a time that goes backwards.

Two clocks:

* **lockstep** — the device runs one period per CONTROL ADVANCE the host sends, so an episode is
  deterministic and equals the in-process one bit for bit. A :class:`~exo_hri_bench.device.faults.
  LinkFaults` link can be emulated here in *device time* (seeded): commands pass the host→device
  injector and arrive at the first period that starts after their arrival time; samples pass the
  device→host injector before the host's receiver sees them. The emulator's WORLD, EPISODE and
  CONTROL packets are not network traffic a real device would see and bypass the injectors.
* **realtime** — the server runs its own 200 Hz deadline clock (:func:`serve`); the host sends a
  command and waits for the next sample, at most ``sample_timeout_s``.

Transports: :class:`UdpTransport` (127.0.0.1 in the tests) and :class:`DirectTransport` (the same
packets handed to an endpoint in this process, no socket: the validation sweeps).
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections import deque

import numpy as np

from exo_hri_bench.device import wire
from exo_hri_bench.device.faults import FaultyTransport, LinkFaults, injectors
from exo_hri_bench.device.protocol import DeviceError
from exo_hri_bench.device.supervisor import STATES, State, fault_name
from exo_hri_bench.estimation.sensors import SensorSample

#: Largest datagram either side reads (every packet of the protocol is smaller).
MAX_DATAGRAM = 1024
#: Lockstep: wall seconds without an authenticated packet before an ACTIVE exo's host is taken for gone.
SILENCE_S = 10.0


class UdpTransport:
    """Datagrams to and from one server address over UDP."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.address = (host, int(port))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(self.address)

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except OSError as exc:  # (ConnectionRefusedError: the kernel heard the port is closed)
            raise DeviceError(f"cannot reach the device at {self.address[0]}:{self.address[1]} "
                              f"({exc.strerror or exc}): is the server running?") from None

    def recv(self, timeout_s: float) -> bytes | None:
        self.sock.settimeout(max(timeout_s, 1e-6))
        try:
            return self.sock.recv(MAX_DATAGRAM)
        except (TimeoutError, ConnectionRefusedError):
            return None

    def close(self) -> None:
        self.sock.close()


class DirectTransport:
    """The endpoint in this process: each packet sent is handled at once, its replies queued."""

    def __init__(self, endpoint) -> None:
        self.endpoint = endpoint
        self._inbox: deque[bytes] = deque()

    def send(self, data: bytes) -> None:
        self._inbox.extend(self.endpoint.handle(data))

    def recv(self, timeout_s: float) -> bytes | None:
        return self._inbox.popleft() if self._inbox else None

    def close(self) -> None:
        self._inbox.clear()


class NetworkExo:
    """ExoDevice over the wire protocol (host side). ``n_values`` 12 for a floating exo (IMU), 8 fixed."""

    #: The session packets this host accepts.
    RECEIVES = (wire.SENSOR, wire.STATUS)

    def __init__(self, transport, psk: bytes, *, rate_hz: float = 200.0, n_values: int = 12, lockstep: bool = True,
                 faults: LinkFaults | None = None, fault_seed: int = 0, reply_timeout_s: float = 1.0,
                 sample_timeout_s: float = 0.02, no_sample_limit_s: float = 2.0) -> None:
        wire.check_key(psk)
        if n_values not in (8, 12):
            raise ValueError(f"n_values is 8 (no IMU) or 12 (got {n_values!r})")
        if faults is not None and not lockstep:  # realtime: the stream's faults on the wall clock
            stream = (wire.COMMAND, wire.SENSOR, wire.OBSERVE)
            transport = FaultyTransport(transport, faults, fault_seed,
                                        faulted=lambda data: len(data) > 6 and data[6] in stream)
        self.transport, self.psk, self.rate_hz = transport, bytes(psk), float(rate_hz)
        self.dt, self.n_values, self.lockstep = 1.0 / self.rate_hz, n_values, bool(lockstep)
        self.reply_timeout_s, self.sample_timeout_s = float(reply_timeout_s), float(sample_timeout_s)
        #: Realtime: wall seconds of commanding without a single fresh sample before the host gives up
        #: (DeviceError): the device stopped answering, or it is a lockstep server.
        self.no_sample_limit_s = float(no_sample_limit_s)
        self._last_sample_wall: float | None = None
        self._up = self._down = None
        if faults is not None and lockstep:  # lockstep: the link's faults in device time
            self._up, self._down = injectors(faults, fault_seed)
        self.session, self._key, self._sequence = 0, b"", time.time_ns()  # a new host's HELLO beats an old one's
        self._rx: wire.Receiver | None = None
        self._device_time = 0.0  # the device clock as its last packet stated it
        self._newest: tuple[int, wire.SensorPacket] | None = None
        self._state = (State.UNCONFIGURED, None, 0)
        self._answerable = 0
        self._refused = False
        #: Samples the host received (fresh) and missed (lost, late or rejected) so far.
        self.samples_received = self.samples_missed = 0

    # ------------------------------------------------------------------------------ session
    def connect(self) -> None:
        """The handshake: HELLO with a fresh nonce, WELCOME back, the session key derived."""
        nonce = os.urandom(wire.NONCE_BYTES)
        hello_rx = wire.Receiver(self.psk, None, (wire.WELCOME,))
        self._send(wire.encode(wire.HELLO, 0, self._next(), 0.0, (nonce,), self.psk))
        deadline = time.monotonic() + self.reply_timeout_s
        while time.monotonic() < deadline:
            data = self.transport.recv(deadline - time.monotonic())
            got = None if data is None else hello_rx.receive(data)
            if got is not None and got[1][0] == nonce:
                header, (_, server_nonce) = got
                self.session, self._device_time = header.session, header.send_time
                self._key = wire.session_key(self.psk, nonce, server_nonce, self.session)
                self._rx = wire.Receiver(self._key, self.session, self.RECEIVES)
                return
        raise DeviceError("no WELCOME from the device (wrong key, no server on that port, or another host's "
                          "session is walking the exo)")

    def close(self) -> None:
        self.transport.close()

    @property
    def link_counts(self) -> dict[str, dict[str, int]] | None:
        """What the emulated link's faults did to the packets each way (sent, dropped, duplicated,
        corrupted), in either mode; None without faults."""
        if self._up is not None:
            return {"up": dict(self._up.counts), "down": dict(self._down.counts)}
        return self.transport.counts if isinstance(self.transport, FaultyTransport) else None

    # ---------------------------------------------------------------------------- lifecycle
    def configure(self) -> None:
        self._operate(wire.CONFIGURE, State.INACTIVE)

    def activate(self) -> None:
        self._operate(wire.ACTIVATE, State.ACTIVE)
        self._last_sample_wall = time.monotonic()

    def deactivate(self) -> None:
        self._operate(wire.DEACTIVATE, State.INACTIVE)

    def stop(self) -> None:
        self._operate(wire.STOP, State.UNCONFIGURED)

    def clear_fault(self) -> None:
        """HOLD or FAULT → INACTIVE (then :meth:`activate`); nothing in another state."""
        self._operate(wire.CLEAR_FAULT, None)
        if self._state[0] in (State.HOLD, State.FAULT):
            raise DeviceError(f"the device refused clear_fault (state {self._state[0].value})")

    def status(self) -> dict:
        """The device's state, fault, lost-command count (from a fresh STATUS), the newest sample's
        sequence number and age (s, device time), and this side's sample and rejection counters."""
        self._operate(wire.STATUS_REQUEST, None)
        state, fault, lost = self._state
        seq, sample = self._newest if self._newest is not None else (0, None)
        return {"state": state.value, "fault": fault, "lost_commands": lost, "sample_sequence": seq,
                "sample_age_s": None if sample is None else self._device_time - sample.sample_time,
                "samples_received": self.samples_received, "samples_missed": self.samples_missed,
                "rejected": dict(self._rx.rejected) if self._rx is not None else {}}

    def arm(self) -> None:
        """From any state to ACTIVE at the present posture: stop, configure, activate (a new episode's
        start; the samples of the last one are forgotten on both sides)."""
        self.stop()
        self._newest = None
        self.configure()
        self.activate()

    def begin_episode(self, q, v, omega: float, seed: int) -> None:
        """Emulator only: a new episode of the simulated world from ``seed``, posed at ``q``, ``v``."""
        body = (int(seed), float(omega), *np.asarray(q, float).tolist(), *np.asarray(v, float).tolist())
        self._send_session(wire.EPISODE, body)
        self._await_status()
        self._newest = None

    def drive(self, omega, omega_desired: float | None, belt_speed_m_s: float) -> None:
        """Emulator only: the simulated wearer's world for the next period (WORLD)."""
        self._send_session(wire.WORLD, wire.world_body(omega, omega_desired, belt_speed_m_s))

    # ----------------------------------------------------------------------------- ExoDevice
    def now(self) -> float:
        return self._device_time

    def read(self) -> SensorSample:
        if self._newest is None:
            raise RuntimeError("NetworkExo.read before any sample arrived")
        p = self._newest[1]
        out = SensorSample.__new__(SensorSample)
        out.t, out.values = p.sample_time, self._values(p)
        return out

    def write(self, joint_targets: np.ndarray) -> None:
        self.exchange(np.asarray(joint_targets, float)[None])

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One COMMAND per row, one period each; the fresh samples that arrived meanwhile (≤ n)."""
        got: list[wire.SensorPacket] = []
        for row in np.asarray(joint_targets, float):
            answers = self._answerable
            body = wire.command_body(wire.CommandPacket(answers, wire.MODE_POSITION, tuple(row.tolist())))
            command = wire.encode(wire.COMMAND, self.session, self._next(), self._device_time, body, self._key)
            if self.lockstep:
                self._lockstep_period(command, got)
            else:
                self._send(command)
                self._collect(got, self.sample_timeout_s, until_sample=True)
                self._check_samples_flow()
        t = np.array([p.sample_time for p in got])
        values = np.array([self._values(p) for p in got]).reshape(len(got), self.n_values)
        return t, values

    def idle(self, periods: int) -> tuple[np.ndarray, np.ndarray]:
        """Lockstep only: let ``periods`` periods pass without sending a command (a host that stopped
        — the fault drills); the samples that arrived."""
        if not self.lockstep:
            raise RuntimeError("idle() is for lockstep devices (a realtime device runs on its own clock)")
        got: list[wire.SensorPacket] = []
        for _ in range(int(periods)):
            self._lockstep_period(None, got)
        t = np.array([p.sample_time for p in got])
        return t, np.array([self._values(p) for p in got]).reshape(len(got), self.n_values)

    def wait_for(self, state: State, timeout_s: float) -> tuple[float, int] | None:
        """Listen (sending nothing) until a packet reports ``state``: the wall time it took and that
        packet's sequence number, or ``None`` after ``timeout_s`` (the watchdog benchmark)."""
        start = time.perf_counter()
        while time.perf_counter() - start < timeout_s:
            data = self.transport.recv(min(0.01, timeout_s))
            if data is not None and self._accept(data, []) is not None and self._state[0] is state:
                return time.perf_counter() - start, self._answerable
        return None

    # ------------------------------------------------------------------------------ inside
    def _check_samples_flow(self) -> None:
        now = time.monotonic()
        if self._last_sample_wall is None:
            self._last_sample_wall = now
        elif now - self._last_sample_wall > self.no_sample_limit_s:
            raise DeviceError(f"no sample from the device for {now - self._last_sample_wall:.2f} s while commanding "
                              f"(state {self._state[0].value}): the link is down, or the server runs in lockstep "
                              "(connect with --lockstep)")

    def _answer_to_advance(self, kind: int | None) -> bool:
        """Whether the period's wait is over: a SENSOR is; a STATUS in its place says why none came."""
        if kind == wire.STATUS and self._refused:
            raise DeviceError("the device refused ADVANCE: it runs in realtime (connect with --realtime)")
        if kind == wire.STATUS and self._state[0] is State.FAULT:
            raise DeviceError(f"the device faulted ({self._state[1]}) and ran no period")
        return kind == wire.SENSOR

    def _lockstep_period(self, command: bytes | None, got: list) -> None:
        start = self._device_time  # the period this command is meant for begins now
        if command is not None and self._up is None:
            self._send(command)
        elif command is not None:
            self._up.send(start, command)
        if self._up is not None:
            for _, data in self._up.deliver(start):
                self._send(data)
        self._send_session(wire.CONTROL, (wire.ADVANCE, 0))
        deadline = time.monotonic() + self.reply_timeout_s
        while True:  # the period's SENSOR: lockstep's tick (the emulator always sends it)
            data = self.transport.recv(deadline - time.monotonic())
            if data is None:
                raise DeviceError("the device did not answer ADVANCE (lockstep)")
            if self._down is None:
                if self._answer_to_advance(self._accept(data, got)):
                    return
                continue
            kind = self._peek_time(data)
            if kind is None:
                continue
            if kind == wire.STATUS:
                self._answer_to_advance(self._accept(data, []))
                continue
            self._down.send(self._device_time, data)  # sent as the period ends
            for _, late in self._down.deliver(self._device_time):
                self._accept(late, got)
            return

    def _peek_time(self, data: bytes):
        """The tick a lockstep SENSOR reports (its send time), read before the link may lose it: the
        host's device clock advances with every period whether or not the sample gets through."""
        got = wire.Receiver(self._key, self.session, self.RECEIVES).receive(data)
        if got is None:
            return None
        self._device_time = got[0].send_time
        return got[0].kind

    def _accept(self, data: bytes, got: list) -> int | None:
        """Check one datagram; keep a fresh sample, note a status. Returns the packet type, or None."""
        checked = self._rx.receive(data)
        if checked is None:
            return None
        header, p = checked
        if not self.lockstep or self._down is None:  # (lockstep with a link: the period's peek set it)
            self._device_time = header.send_time
        state = STATES[p.state] if p.state < len(STATES) else State.FAULT
        self._state = (state, fault_name(p.fault), p.lost_commands)
        self._answerable = header.sequence  # a command answers the newest packet that showed the device's state
        self._refused = header.kind == wire.STATUS and p.refused
        self._keep(header, p, got)
        return header.kind

    def _keep(self, header: wire.Header, p, got: list) -> None:
        """Keep a fresh data packet (here a SENSOR) in ``got``; a STATUS only told the state."""
        if header.kind == wire.SENSOR:
            previous = self._newest[0] if self._newest is not None else None
            if previous is not None and header.sequence > previous + 1:
                self.samples_missed += header.sequence - previous - 1  # (counts STATUS packets between too)
            self._newest = (header.sequence, p)
            self.samples_received += 1
            self._last_sample_wall = time.monotonic()
            got.append(p)

    def _collect(self, got: list, timeout_s: float, until_sample: bool) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            data = self.transport.recv(deadline - time.monotonic())
            if data is None:
                return
            if self._accept(data, got) == wire.SENSOR and until_sample:
                return

    def _operate(self, op: int, expect: State | None) -> None:
        self._send_session(wire.CONTROL, (op, 0))
        self._await_status()
        if self._refused or (expect is not None and self._state[0] is not expect):
            raise DeviceError(f"the device refused {wire.OPERATIONS[op]} (state {self._state[0].value}, "
                              f"fault {self._state[1]})")

    def _await_status(self) -> None:
        deadline = time.monotonic() + self.reply_timeout_s
        while time.monotonic() < deadline:
            data = self.transport.recv(deadline - time.monotonic())
            if data is not None and self._accept(data, []) == wire.STATUS:
                return
        raise DeviceError("the device did not answer (no STATUS)")

    def _send_session(self, kind: int, body: tuple) -> None:
        if self._rx is None:
            raise DeviceError("not connected: call connect() first")
        self._send(wire.encode(kind, self.session, self._next(), self._device_time, body, self._key))

    def _send(self, data: bytes) -> None:
        self.transport.send(data)

    def _next(self) -> int:
        self._sequence += 1
        return self._sequence

    def _values(self, p: wire.SensorPacket) -> np.ndarray:
        return np.array((*p.q, *p.motor_torque, *p.imu)[: self.n_values])


class ServerThread:
    """:func:`serve` of ``endpoint`` in a daemon thread on 127.0.0.1 (a free port, :attr:`port`) until
    :meth:`close`."""

    def __init__(self, endpoint, **serve_kwargs) -> None:
        import threading

        bound, self._stopping, ready = [], threading.Event(), threading.Event()
        self._thread = threading.Thread(target=lambda: serve(
            endpoint, 0, stop=self._stopping.is_set, on_bound=lambda port: (bound.append(port), ready.set()),
            **serve_kwargs), daemon=True)
        self._thread.start()
        if not ready.wait(5.0):
            raise DeviceError("the UDP server thread did not start")
        self.port = bound[0]

    def close(self) -> None:
        self._stopping.set()
        self._thread.join(5.0)


def carrier(endpoint, transport: str):
    """A host's transport to ``endpoint`` in this process: ``"direct"`` (no socket) or ``"udp"`` (a
    :class:`ServerThread` on 127.0.0.1). Returns (transport, the server thread or None)."""
    if transport == "direct":
        return DirectTransport(endpoint), None
    if transport == "udp":
        server = ServerThread(endpoint)
        return UdpTransport(server.port), server
    raise ValueError(f"transport is 'direct' or 'udp' (got {transport!r})")


def serve(endpoint, port: int, *, host: str = "127.0.0.1", duration_s: float | None = None,
          stop=None, on_bound=None, silence_s: float = SILENCE_S, max_datagrams_per_period: int = 64,
          on_status=None, status_every_s: float = 10.0) -> dict:
    """Serve ``endpoint`` on UDP ``host:port`` until ``duration_s`` (wall) passes or ``stop()`` is true.

    Lockstep: a period per ADVANCE, never one on its own (a slow host is waited for, so parity holds
    whatever the agent's pace). If no *authenticated* packet came for ``silence_s`` of wall time
    while the exo is ACTIVE, the host is taken for gone and the exo latches HOLD at once (junk
    datagrams do not count as a host).
    Realtime: a period every ``endpoint.device.dt`` by the monotonic clock (the supervisor's watchdog
    holds a silent host's exo within 10 periods; before any WORLD, when no period runs, the
    ``silence_s`` rule does), packets handled in between, at most ``max_datagrams_per_period`` per
    period (the rest of a flood waits in the socket's buffer or is dropped by the kernel: a flood
    costs periods, never the clock); the timing errors (how late each period started, s) are
    returned with the counts.
    Replies go to the address of the packet they answer; SENSOR packets in realtime to the last
    address that sent an authenticated packet. ``on_status(elapsed_s, status)`` is called every
    ``status_every_s`` of wall time (a progress line)."""
    if not (math.isfinite(silence_s) and silence_s > 0):
        raise ValueError(f"silence_s must be a positive number of seconds (got {silence_s!r})")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, int(port)))
    if on_bound is not None:
        on_bound(sock.getsockname()[1])
    dt = endpoint.device.dt
    start = time.monotonic()
    end = None if duration_s is None else start + float(duration_s)
    lateness: list[float] = []
    peer = None
    k = datagrams = 0
    heard = time.monotonic()  # when the last authenticated packet came
    next_status = start + status_every_s
    try:
        while (end is None or time.monotonic() < end) and not (stop is not None and stop()):
            if on_status is not None and time.monotonic() >= next_status:
                next_status += status_every_s
                on_status(time.monotonic() - start, endpoint.status())
            if endpoint.lockstep:
                sock.settimeout(min(silence_s, 0.1))  # (and look at stop() ten times a second)
                try:
                    data, addr = sock.recvfrom(MAX_DATAGRAM)
                except TimeoutError:
                    data = None
                if data is not None:
                    datagrams += 1
                    peer, authenticated = _answer(sock, endpoint, data, addr, peer)
                    heard = time.monotonic() if authenticated else heard
                else:
                    heard = _hold_if_silent(sock, endpoint, peer, heard, silence_s)
                continue
            due = start + (k + 1) * dt
            handled = 0
            while (now := time.monotonic()) < due and handled < max_datagrams_per_period:
                sock.settimeout(due - now)
                try:
                    data, addr = sock.recvfrom(MAX_DATAGRAM)
                except TimeoutError:
                    break
                handled += 1
                peer, authenticated = _answer(sock, endpoint, data, addr, peer)
                heard = time.monotonic() if authenticated else heard
            datagrams += handled
            lateness.append(time.monotonic() - due)
            k += 1
            if not endpoint.has_world:  # no world yet: nothing to simulate, so no watchdog either
                heard = _hold_if_silent(sock, endpoint, peer, heard, silence_s)
                continue
            packet = endpoint.tick()
            if packet is not None and peer is not None:
                sock.sendto(packet, peer)
    finally:
        sock.close()
    late = sum(x > dt for x in lateness)
    return {"periods": k, "datagrams": datagrams, "late_periods": late, "lateness_s": lateness,
            **endpoint.status()}


def _answer(sock, endpoint, data: bytes, addr, peer) -> tuple:
    """Handle one datagram and send its replies back: the host's address (this one if it
    authenticated, else ``peer``) and whether it did."""
    before = endpoint.accepted
    for reply in endpoint.handle(data):
        sock.sendto(reply, addr)
    authenticated = endpoint.accepted > before
    return (addr if authenticated else peer), authenticated


def _hold_if_silent(sock, endpoint, peer, heard: float, silence_s: float) -> float:
    """After ``silence_s`` without an authenticated packet since ``heard``, hold an ACTIVE exo (and
    tell ``peer``); the time the silence clock counts from next."""
    if time.monotonic() - heard < silence_s:
        return heard
    packet = endpoint.host_silent()
    if packet is not None and peer is not None:
        sock.sendto(packet, peer)
    return time.monotonic()
