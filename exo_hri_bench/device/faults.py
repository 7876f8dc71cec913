"""A seeded fault injector for packet links: what a lossy, jittery network does to a stream of packets.

:class:`FaultInjector` sits on either side of a link. Each packet sent at time ``t`` comes out zero or
more times, each with the time it arrives: dropped (``loss``, or in ``burst_length``-long bursts
starting with probability ``burst``), delayed (a fixed ``delay_s`` plus a uniform ``jitter_s``,
which reorders packets whose arrival times cross), duplicated (``duplicate``) or corrupted (one to
three bytes flipped, ``corrupt``). All draws come from one generator seeded at construction, so a
faulty session replays exactly in lockstep (device time); in realtime (:class:`FaultyTransport`, the
wall clock) the same draws meet packets in the order the clock brings them.
"""

from __future__ import annotations

import heapq
import time
from collections import deque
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

    def next_arrival(self) -> float | None:
        """When the earliest packet still in flight arrives, or None."""
        return self._queue[0][0] if self._queue else None

    def deliver(self, until: float) -> list[tuple[float, bytes]]:
        """The packets that have arrived by time ``until``, earliest first."""
        out = []
        while self._queue and self._queue[0][0] <= until:
            arrival, _, data = heapq.heappop(self._queue)
            out.append((arrival, data))
        return out


def injectors(faults: LinkFaults, seed: int) -> tuple[FaultInjector, FaultInjector]:
    """The host → device and device → host injectors of a link with ``faults``, seeded from ``seed``."""
    up, down = np.random.SeedSequence(seed).spawn(2)
    return FaultInjector(faults, int(up.generate_state(1)[0])), FaultInjector(faults, int(down.generate_state(1)[0]))


class FaultyTransport:
    """A realtime link with ``faults``: a transport (``send``, ``recv(timeout_s)``, ``close``) whose
    packets each way pass a :class:`FaultInjector` on the wall clock (``clock``, s). A delayed packet
    goes out when the host next sends or listens; the host listens in every period, so a delay is
    kept to within the transport's polling (1 ms). Only the packets ``faulted(data)`` picks meet the
    faults (as in lockstep, the stream: commands and samples); the rest pass as they are.
    :attr:`counts`: each direction's injector counts."""

    POLL_S = 0.001

    def __init__(self, transport, faults: LinkFaults, seed: int, clock=time.monotonic, faulted=None) -> None:
        self.transport, self._clock = transport, clock
        self._up, self._down = injectors(faults, seed)
        self._ready: deque[bytes] = deque()
        self._faulted = faulted or (lambda data: True)

    @property
    def counts(self) -> dict[str, dict[str, int]]:
        return {"up": dict(self._up.counts), "down": dict(self._down.counts)}

    def send(self, data: bytes) -> None:
        if not self._faulted(data):
            self.transport.send(data)
            return
        self._up.send(self._clock(), data)
        self._flush()

    def _flush(self) -> None:
        now = self._clock()
        for _, data in self._up.deliver(now):
            self.transport.send(data)
        self._ready.extend(data for _, data in self._down.deliver(now))

    def recv(self, timeout_s: float) -> bytes | None:
        deadline = self._clock() + max(0.0, float(timeout_s))
        while True:
            self._flush()
            if self._ready:
                return self._ready.popleft()
            now = self._clock()
            wait = max(deadline - now, 0.0)
            for due in (self._up.next_arrival(), self._down.next_arrival()):
                if due is not None:
                    wait = min(wait, max(due - now, 0.0))
            data = self.transport.recv(min(wait, self.POLL_S * 10) if wait > 0 else 0.0)
            if data is not None and not self._faulted(data):
                return data
            if data is not None:
                self._down.send(self._clock(), data)  # in flight from now
            elif self._clock() >= deadline:
                self._flush()
                return self._ready.popleft() if self._ready else None

    def close(self) -> None:
        self.transport.close()
