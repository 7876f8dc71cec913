"""The wire format between a host controller and a (real or emulated) networked exo, and its checks.

Fixed-size little-endian packets (``struct``), float64 throughout so a recorded session replays
exactly. Every packet is a header, a body and an HMAC-SHA256 tag over both:

    header  magic "EXOH" | version u16 | type u8 | pad u8 | session u32 | sequence u64 | send time f64
    HELLO   client nonce (16 bytes)                                   host → device, tag by the pre-shared key
    WELCOME client nonce, server nonce (16 bytes each)                device → host, tag by the pre-shared key
    SENSOR  sample time f64 | last command sequence seen u64 | state u8 | fault u8 | pad u16 |
            lost commands u32 | q (4 f64) | motor torque (4 f64) | IMU (4 f64)
    COMMAND answers sample sequence u64 | mode u8 | pad (7) | four joint targets (f64), or E_eff in the
            first in the "split" mode (the 200 Hz loop then runs on the device)
    CONTROL operation u8 | pad (7) | argument u64                     host → device: the lifecycle
            (configure, activate, deactivate, stop, clear fault), a status request, and in lockstep
            ADVANCE — "run one period now"
    STATUS  as SENSOR, answering a CONTROL (the state after it; the readings are the last sample's),
            its first pad byte 1 if the operation was refused
    WORLD   periods u32 | pad (4) | desired frequency f64 (NaN: the emulator's own, or relaxed) | belt speed f64 |
            cadence (32 f64)                                          host → emulator only
    EPISODE seed u64 | cadence f64 | q (4 f64) | q̇ (4 f64)           host → emulator only
    OBSERVE agent period u64 | last command sequence seen u64 | state u8 | fault u8 | done u8 | pad u8 |
            lost E_eff commands u32 | E_eff applied f64 | reward f64 | observation (E, E_avg, ω, ω_avg:
            4 f64) | time, ω, ρ, E, E_eff, ΔE jump (6 f64)     device → host, split mode: each agent period
    BEGIN   seed u64 | user index i64 (−1: the task's own)      host → device, split mode: a new episode

In split mode (:mod:`exo_hri_bench.simulator.split`) the host sends COMMANDs of mode split (E_eff
in the first target) at the agent rate and the device answers each agent period with an OBSERVE;
SENSOR, WORLD and EPISODE are not used.

WORLD and EPISODE exist only for the emulator (``exo-hri-bench device serve``): they carry what a
simulation needs and a real device has in the world instead — the cadence the simulated wearer feels,
their hidden desired frequency, the treadmill, the pose an episode starts from. A real Indego
answers neither.

The session key is HMAC-SHA256(pre-shared key, "exo-hri-bench session" | client nonce | server nonce |
session id): packets of one session cannot be replayed into another. :class:`Receiver` accepts a
packet only if its length, magic, version, type, session and tag are right and its sequence number
is above the last one accepted of its type; anything else is counted by reason and dropped — never raised.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
from dataclasses import dataclass

import numpy as np

MAGIC = b"EXOH"
VERSION = 1
HELLO, WELCOME, SENSOR, COMMAND, CONTROL, STATUS, WORLD, EPISODE, OBSERVE, BEGIN = 1, 2, 3, 4, 5, 6, 7, 8, 9, 10
MODE_POSITION, MODE_SPLIT = 0, 1
#: CONTROL operations.
CONFIGURE, ACTIVATE, DEACTIVATE, STOP, CLEAR_FAULT, ADVANCE, STATUS_REQUEST = 1, 2, 3, 4, 5, 6, 7
OPERATIONS = {CONFIGURE: "configure", ACTIVATE: "activate", DEACTIVATE: "deactivate", STOP: "stop",
              CLEAR_FAULT: "clear_fault", ADVANCE: "advance", STATUS_REQUEST: "status"}
#: Cadence samples a WORLD packet carries (an agent period of sensor periods fits).
WORLD_PERIODS = 32
NONCE_BYTES = 16
KEY_BYTES = 32
TAG_BYTES = 32

_HEADER = struct.Struct("<4sHBxIQd")
_BODIES = {
    HELLO: struct.Struct("<16s"),
    WELCOME: struct.Struct("<16s16s"),
    SENSOR: struct.Struct("<dQBBxxI4d4d4d"),
    COMMAND: struct.Struct("<QB7x4d"),
    CONTROL: struct.Struct("<B7xQ"),
    STATUS: struct.Struct("<dQBBBxI4d4d4d"),
    WORLD: struct.Struct(f"<I4xdd{WORLD_PERIODS}d"),
    EPISODE: struct.Struct("<Qd4d4d"),
    OBSERVE: struct.Struct("<QQBBBxIdd4d6d"),
    BEGIN: struct.Struct("<Qq"),
}
#: Total packet size per type (header + body + tag).
SIZES = {kind: _HEADER.size + body.size + TAG_BYTES for kind, body in _BODIES.items()}
#: Reasons a packet is rejected (the :class:`Receiver`'s counters).
REJECTIONS = ("truncated", "bad_magic", "wrong_version", "bad_type", "bad_tag", "old_session", "replayed",
              "unexpected_type", "malformed")


@dataclass(frozen=True)
class Header:
    kind: int
    session: int
    sequence: int
    send_time: float


@dataclass(frozen=True)
class SensorPacket:
    sample_time: float
    last_command_seen: int
    state: int
    fault: int
    lost_commands: int
    q: tuple[float, ...]
    motor_torque: tuple[float, ...]
    imu: tuple[float, ...]


@dataclass(frozen=True)
class StatusPacket(SensorPacket):
    """A SENSOR's fields and whether the CONTROL it answers was refused."""

    refused: bool = False


def status_body(p: SensorPacket, refused: bool) -> tuple:
    return (p.sample_time, p.last_command_seen, p.state, p.fault, int(refused), p.lost_commands, *p.q,
            *p.motor_torque, *p.imu)


@dataclass(frozen=True)
class ObservePacket:
    """An agent period's end on a split-mode device: the agent's observation, the step's reward under
    the task's deployable reward, the deployable info (:data:`OBSERVE_INFO`) and the device's state."""

    period: int
    last_command_seen: int
    state: int
    fault: int
    done: bool
    lost_commands: int
    e_eff: float
    reward: float
    observation: tuple[float, ...]
    info: tuple[float, ...]


#: The info entries an OBSERVE carries, in order (what a device has: no hidden state).
OBSERVE_INFO = ("time_s", "omega", "rho", "energy", "e_eff", "energy_jump")


def observe_body(p: ObservePacket) -> tuple:
    return (p.period, p.last_command_seen, p.state, p.fault, int(p.done), p.lost_commands, p.e_eff, p.reward,
            *p.observation, *p.info)


@dataclass(frozen=True)
class CommandPacket:
    answers: int
    mode: int
    targets: tuple[float, ...]


def session_key(psk: bytes, client_nonce: bytes, server_nonce: bytes, session: int) -> bytes:
    """The per-session key both ends derive after the handshake."""
    check_key(psk)
    msg = b"exo-hri-bench session" + client_nonce + server_nonce + struct.pack("<I", session)
    return hmac.new(psk, msg, hashlib.sha256).digest()


def check_key(key: bytes) -> None:
    if not isinstance(key, bytes | bytearray) or len(key) != KEY_BYTES:
        raise ValueError(f"a pre-shared key is {KEY_BYTES} bytes (got {type(key).__name__} of "
                         f"{len(key) if isinstance(key, bytes | bytearray) else '?'})")


def encode(kind: int, session: int, sequence: int, send_time: float, body: tuple, key: bytes) -> bytes:
    """One packet of type ``kind`` with ``body``'s fields in the layout's order, tagged with ``key``."""
    raw = _HEADER.pack(MAGIC, VERSION, kind, session, sequence, send_time) + _BODIES[kind].pack(*body)
    return raw + hmac.new(key, raw, hashlib.sha256).digest()


def sensor_body(p: SensorPacket) -> tuple:
    return (p.sample_time, p.last_command_seen, p.state, p.fault, p.lost_commands, *p.q, *p.motor_torque, *p.imu)


def command_body(p: CommandPacket) -> tuple:
    return (p.answers, p.mode, *p.targets)


@dataclass(frozen=True)
class ControlPacket:
    operation: int
    argument: int


@dataclass(frozen=True)
class WorldPacket:
    omega_desired: float | None
    belt_speed: float
    omega: tuple[float, ...]


@dataclass(frozen=True)
class EpisodePacket:
    seed: int
    omega: float
    q: tuple[float, ...]
    v: tuple[float, ...]


@dataclass(frozen=True)
class BeginPacket:
    seed: int
    user_index: int


def world_body(omega, omega_desired: float | None, belt_speed: float) -> tuple:
    """WORLD's fields for a period of ``len(omega)`` (≤ :data:`WORLD_PERIODS`) cadence samples."""
    omega = [float(x) for x in omega]
    if not 1 <= len(omega) <= WORLD_PERIODS:
        raise ValueError(f"a WORLD packet carries 1 to {WORLD_PERIODS} cadence samples (got {len(omega)})")
    return (len(omega), math.nan if omega_desired is None else float(omega_desired), float(belt_speed),
            *omega, *[0.0] * (WORLD_PERIODS - len(omega)))


def _parse_body(kind: int, fields: tuple):
    if kind == CONTROL:
        return ControlPacket(fields[0], fields[1])
    if kind == WORLD:
        n = fields[0]
        if not 1 <= n <= WORLD_PERIODS:
            return None
        return WorldPacket(None if math.isnan(fields[1]) else fields[1], fields[2], tuple(fields[3:3 + n]))
    if kind == EPISODE:
        return EpisodePacket(fields[0], fields[1], tuple(fields[2:6]), tuple(fields[6:10]))
    if kind == SENSOR:
        return SensorPacket(fields[0], fields[1], fields[2], fields[3], fields[4], tuple(fields[5:9]),
                            tuple(fields[9:13]), tuple(fields[13:17]))
    if kind == STATUS:
        if fields[4] not in (0, 1):
            return None
        return StatusPacket(fields[0], fields[1], fields[2], fields[3], fields[5], tuple(fields[6:10]),
                            tuple(fields[10:14]), tuple(fields[14:18]), bool(fields[4]))
    if kind == COMMAND:
        return CommandPacket(fields[0], fields[1], tuple(fields[2:6]))
    if kind == OBSERVE:
        if fields[4] not in (0, 1):
            return None
        return ObservePacket(fields[0], fields[1], fields[2], fields[3], bool(fields[4]), fields[5], fields[6],
                             fields[7], tuple(fields[8:12]), tuple(fields[12:18]))
    if kind == BEGIN:
        return BeginPacket(fields[0], fields[1]) if fields[1] >= -1 else None
    return fields


class Receiver:
    """Checks incoming packets of one session; counts every rejection by reason. ``key`` is the
    session key (or the pre-shared key for the handshake's packets, ``session`` 0; ``None`` accepts
    the session a WELCOME names).

    ``ordered``: each type's sequence numbers must increase (session packets); the handshake's
    receiver is unordered — a HELLO's freshness is its nonce, which the device remembers, so no host
    clock and no sequence number a key holder once sent can lock a later host out.
    ``previous``: the keys of earlier sessions by id, so that their late packets are counted as
    ``old_session`` (checked with their own key) rather than as forgeries."""

    def __init__(self, key: bytes, session: int | None, accept: tuple[int, ...], *, ordered: bool = True,
                 previous: dict[int, bytes] | None = None) -> None:
        self.key, self.session, self.accept, self.ordered = key, session, accept, ordered
        self.previous = previous if previous is not None else {}
        #: The last sequence number accepted, per packet type: each type's stream must increase (a
        #: packet type may travel another path — the emulator's WORLD is not network traffic).
        self.last_sequence = dict.fromkeys(accept, -1)
        self.rejected = dict.fromkeys(REJECTIONS, 0)
        self.accepted = 0

    def receive(self, data: bytes) -> tuple[Header, object] | None:
        """The packet's header and body if it passes every check, else ``None`` (and one count)."""
        reason = self._check(data)
        if isinstance(reason, str):
            self.rejected[reason] += 1
            return None
        return reason

    def _check(self, data):
        if not isinstance(data, bytes | bytearray) or len(data) < _HEADER.size + TAG_BYTES:
            return "truncated"
        magic, version, kind, session, sequence, send_time = _HEADER.unpack_from(data)
        if magic != MAGIC:
            return "bad_magic"
        if version != VERSION:
            return "wrong_version"
        if kind not in _BODIES:
            return "bad_type"
        if len(data) != SIZES[kind]:
            return "truncated"
        raw, tag = bytes(data[:-TAG_BYTES]), bytes(data[-TAG_BYTES:])
        if not hmac.compare_digest(hmac.new(self.key, raw, hashlib.sha256).digest(), tag):
            old = self.previous.get(session) if session != self.session else None
            if old is not None and hmac.compare_digest(hmac.new(old, raw, hashlib.sha256).digest(), tag):
                return "old_session"  # authentic, but of a session that has ended
            return "bad_tag"  # forged, corrupted, or another key
        if self.session is not None and session != self.session:
            return "old_session"
        if kind not in self.accept:
            return "unexpected_type"
        if self.ordered and sequence <= self.last_sequence[kind]:
            return "replayed"
        if not np.isfinite(send_time):
            return "bad_tag"  # an authenticated sender never stamps a non-finite time
        fields = _BODIES[kind].unpack_from(data, _HEADER.size)
        body = _parse_body(kind, fields)
        if body is None or not _finite(body):
            return "malformed"  # authenticated, yet not a packet this protocol sends
        self.last_sequence[kind] = sequence
        self.accepted += 1
        return Header(kind, session, sequence, send_time), body


def _finite(body) -> bool:
    """Whether a body's numbers are finite where the protocol needs them to be (a sensor reading or
    a command may be NaN on purpose — the supervisor decides about commands — so those pass)."""
    if isinstance(body, WorldPacket):
        return math.isfinite(body.belt_speed) and all(math.isfinite(x) for x in body.omega) and (
            body.omega_desired is None or math.isfinite(body.omega_desired))
    if isinstance(body, EpisodePacket):
        return all(math.isfinite(x) for x in (body.omega, *body.q, *body.v))
    return True
