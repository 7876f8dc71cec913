"""A seeded fault injector for packet links: what a lossy, jittery network does to a stream of packets.

:class:`FaultInjector` sits on either side of a link. Each packet sent at time ``t`` comes out zero or
more times, each with the time it arrives: dropped (``loss``, or in ``burst_length``-long bursts
starting with probability ``burst``), delayed (a fixed ``delay_s`` plus a uniform ``jitter_s``,
which reorders packets whose arrival times cross), duplicated (``duplicate``) or corrupted (one to
three bytes flipped, ``corrupt``). All draws come from one generator seeded at construction, so a
faulty session replays exactly.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from exo_hri_bench.validation import bounded, check_bounds


@dataclass(frozen=True)
class LinkFaults:
    """What the link does to each packet (probabilities per packet; times in s)."""

    loss: float = bounded(0.0, 0.0, 1.0)
    burst: float = bounded(0.0, 0.0, 1.0)
    burst_length: int = bounded(5, 1, 1000, integer=True)
    delay_s: float = bounded(0.0, 0.0, 10.0, "s")
    jitter_s: float = bounded(0.0, 0.0, 10.0, "s")
    duplicate: float = bounded(0.0, 0.0, 1.0)
    corrupt: float = bounded(0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        check_bounds(self)


class FaultInjector:
    """Packets in, (arrival time, packet) out, in arrival order."""

    def __init__(self, faults: LinkFaults, seed: int) -> None:
        self.faults = faults
        self._rng = np.random.default_rng(seed)
        self._queue: list[tuple[float, int, bytes]] = []
        self._order = 0  # ties in arrival time keep the send order
        self._burst_left = 0
        self.counts = {"sent": 0, "dropped": 0, "duplicated": 0, "corrupted": 0}

    def send(self, t: float, packet: bytes) -> None:
        """Hand ``packet`` to the link at time ``t``."""
        f, rng = self.faults, self._rng
        self.counts["sent"] += 1
        if self._burst_left == 0 and f.burst > 0 and rng.random() < f.burst:
            self._burst_left = f.burst_length
        if self._burst_left > 0:
            self._burst_left -= 1
            self.counts["dropped"] += 1
            return
        if f.loss > 0 and rng.random() < f.loss:
            self.counts["dropped"] += 1
            return
        copies = 2 if f.duplicate > 0 and rng.random() < f.duplicate else 1
        self.counts["duplicated"] += copies - 1
        for _ in range(copies):
            data = packet
            if f.corrupt > 0 and rng.random() < f.corrupt and len(packet):
                buf = bytearray(packet)
                for i in rng.integers(0, len(buf), int(rng.integers(1, 4))):
                    buf[int(i)] ^= int(rng.integers(1, 256))
                data = bytes(buf)
                self.counts["corrupted"] += 1
            arrival = t + f.delay_s + (rng.uniform(0.0, f.jitter_s) if f.jitter_s > 0 else 0.0)
            heapq.heappush(self._queue, (arrival, self._order, data))
            self._order += 1

    def deliver(self, until: float) -> list[tuple[float, bytes]]:
        """The packets that have arrived by time ``until``, earliest first."""
        out = []
        while self._queue and self._queue[0][0] <= until:
            arrival, _, data = heapq.heappop(self._queue)
            out.append((arrival, data))
        return out
