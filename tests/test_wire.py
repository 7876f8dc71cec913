"""The wire format (issue 19): round trips, and every kind of bad packet rejected and counted, never
raised — thousands of random packets included."""

from __future__ import annotations

import os

import numpy as np
import pytest

from exo_hri_bench.device import wire

PSK = bytes(range(32))
KEY = wire.session_key(PSK, b"c" * 16, b"s" * 16, 7)
SAMPLE = wire.SensorPacket(0.125, 41, 2, 0, 3, (0.1, -0.2, 0.3, 0.4), (1.5, -2.5, 3.5, 4.5), (0.01, 0.02, 9.8, 0.0))


def _sensor(seq: int, key: bytes = KEY, session: int = 7) -> bytes:
    return wire.encode(wire.SENSOR, session, seq, 0.126, wire.sensor_body(SAMPLE), key)


def test_round_trip_is_exact():
    rx = wire.Receiver(KEY, 7, (wire.SENSOR, wire.COMMAND))
    header, body = rx.receive(_sensor(1))
    assert header == wire.Header(wire.SENSOR, 7, 1, 0.126) and body == SAMPLE
    cmd = wire.CommandPacket(41, wire.MODE_POSITION, (0.5, 0.25, 0.125, 1 / 3))
    header, body = rx.receive(wire.encode(wire.COMMAND, 7, 2, 0.2, wire.command_body(cmd), KEY))
    assert body == cmd and len(_sensor(3)) == wire.SIZES[wire.SENSOR]


@pytest.mark.parametrize("case, reason", [
    ("flipped bit", "bad_tag"), ("wrong key", "bad_tag"), ("replayed", "replayed"), ("old sequence", "replayed"),
    ("previous session", "old_session"), ("truncated", "truncated"), ("wrong version", "wrong_version"),
    ("bad magic", "bad_magic"), ("unexpected type", "unexpected_type"),
])
def test_each_bad_packet_is_rejected_and_counted(case, reason):
    rx = wire.Receiver(KEY, 7, (wire.SENSOR,))
    assert rx.receive(_sensor(10)) is not None
    good = bytearray(_sensor(11))
    if case == "flipped bit":
        good[40] ^= 0x04
        data = bytes(good)
    elif case == "wrong key":
        data = _sensor(11, key=bytes(32))
    elif case == "replayed":
        data = _sensor(10)
    elif case == "old sequence":
        data = _sensor(5)
    elif case == "previous session":  # a valid packet of session 6, under its own key
        data = _sensor(11, key=wire.session_key(PSK, b"c" * 16, b"s" * 16, 6), session=6)
        rx_old = wire.Receiver(wire.session_key(PSK, b"c" * 16, b"s" * 16, 6), 7, (wire.SENSOR,))
        assert rx_old.receive(data) is None and rx_old.rejected["old_session"] == 1
    elif case == "truncated":
        data = bytes(good[:-1])
    elif case == "wrong version":
        good[4] = 9
        data = bytes(good)
    elif case == "bad magic":
        good[0] = ord("X")
        data = bytes(good)
    else:
        data = wire.encode(wire.COMMAND, 7, 11, 0.1, (0, 0, 0.0, 0.0, 0.0, 0.0), KEY)
    if case != "previous session":
        assert rx.receive(data) is None
        assert rx.rejected[reason] == 1 and sum(rx.rejected.values()) == 1
    assert rx.receive(_sensor(12)) is not None  # and the stream goes on


def test_thousands_of_random_packets_never_raise():
    rng = np.random.default_rng(0)
    rx = wire.Receiver(KEY, 7, (wire.SENSOR, wire.COMMAND))
    good = _sensor(1)
    for i in range(5000):
        kind = i % 3
        if kind == 0:  # random bytes of random length
            data = os.urandom(int(rng.integers(0, 300)))
        elif kind == 1:  # a real packet with bytes flipped
            b = bytearray(good)
            for j in rng.integers(0, len(b), int(rng.integers(1, 4))):
                b[j] ^= int(rng.integers(1, 256))
            data = bytes(b)
        else:  # a real header over a random body (right length)
            data = good[:28] + os.urandom(len(good) - 28)
        assert rx.receive(data) is None
    assert rx.accepted == 0 and sum(rx.rejected.values()) == 5000
    assert rx.receive(None) is None and rx.receive("text") is None  # not even bytes


def test_keys_must_be_32_bytes():
    with pytest.raises(ValueError, match="32 bytes"):
        wire.session_key(b"short", b"c" * 16, b"s" * 16, 1)
