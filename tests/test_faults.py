"""The link fault injector (issue 19) with the wire receiver behind it: under loss, jitter, reordering,
duplicates and corruption the receiver accepts only intact packets, in strictly increasing order, and
never raises; the injector is deterministic in its seed."""

from __future__ import annotations

import pytest

from exo_hri_bench.device import wire
from exo_hri_bench.device.faults import FaultInjector, LinkFaults
from exo_hri_bench.validation import ConfigError

KEY = wire.session_key(bytes(range(32)), b"c" * 16, b"s" * 16, 3)
SAMPLE = wire.SensorPacket(0.0, 0, 2, 0, 0, (0.1,) * 4, (0.2,) * 4, (0.3,) * 4)


def _run(faults: LinkFaults, seed: int, n: int = 12_000, dt: float = 0.005):
    link = FaultInjector(faults, seed)
    rx = wire.Receiver(KEY, 3, (wire.SENSOR,))
    accepted = []
    for k in range(n):
        link.send(k * dt, wire.encode(wire.SENSOR, 3, k, k * dt, wire.sensor_body(SAMPLE), KEY))
        for _, data in link.deliver(k * dt):
            got = rx.receive(data)
            if got is not None:
                accepted.append(got[0].sequence)
    for _, data in link.deliver(float("inf")):
        got = rx.receive(data)
        if got is not None:
            accepted.append(got[0].sequence)
    return link, rx, accepted


def test_a_bad_link_lets_only_intact_packets_through_in_order():
    """60 s at 200 Hz, 20 % loss, 10 ± 30 ms jitter, duplicates, corruption."""
    faults = LinkFaults(loss=0.2, delay_s=0.01, jitter_s=0.03, duplicate=0.05, corrupt=0.02)
    link, rx, accepted = _run(faults, seed=1)
    assert accepted == sorted(set(accepted))  # strictly increasing: no replay, no time going backwards
    sent = link.counts["sent"]
    assert 0.75 * sent < len(accepted) + rx.rejected["replayed"] < 0.85 * sent + link.counts["duplicated"]
    assert rx.rejected["bad_tag"] > 0 and rx.rejected["replayed"] > 0  # corrupted and late/duplicate packets
    assert rx.accepted == len(accepted)


def test_bursts_drop_runs_of_packets():
    link, rx, accepted = _run(LinkFaults(burst=0.01, burst_length=20), seed=2, n=4000)
    gaps = [b - a for a, b in zip(accepted, accepted[1:], strict=False)]
    assert max(gaps) > 20 and link.counts["dropped"] >= 20


def test_the_injector_replays_exactly_from_its_seed():
    faults = LinkFaults(loss=0.1, jitter_s=0.02, duplicate=0.1, corrupt=0.05)
    assert _run(faults, seed=5, n=2000)[2] == _run(faults, seed=5, n=2000)[2]
    assert _run(faults, seed=5, n=2000)[2] != _run(faults, seed=6, n=2000)[2]


def test_faults_are_bounded():
    with pytest.raises(ConfigError, match="loss"):
        LinkFaults(loss=1.5)
