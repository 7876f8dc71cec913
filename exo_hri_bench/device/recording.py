"""Recording device sessions to MCAP (rosbag2's default format) and replaying them.

:class:`SessionRecorder` writes one MCAP file per session: a channel per topic, JSON messages whose
floats are written with Python's shortest round-trip repr (so every float64 comes back exactly), log
times from the *device* clock (never the wall clock: the same session written twice gives the same
bytes), and the session's metadata (package version, git commit, config, seeds). Key material is
refused in metadata.

:class:`RecordingDevice` wraps any :class:`~exo_hri_bench.device.protocol.ExoDevice` and records each
block call — the commands sent and the samples that came back — on ``/exo/commands`` and
``/exo/samples``; a controller adds its own topics (``/controller/estimate``, ``/agent/action``,
``/safety/events``, ``/exo/status``) through :meth:`SessionRecorder.write`.

:class:`ReplayExo` is an ExoDevice that serves a recording's samples in the blocks they came in, so a
recorded session runs through a controller again (a "dry run"); it measures how far the commands it
is sent stray from the recorded ones. :func:`export_csv` writes each topic as a CSV for analysis.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from exo_hri_bench import __version__
from exo_hri_bench.estimation.sensors import SensorSample

TOPICS = ("/exo/commands", "/exo/samples", "/exo/status", "/controller/estimate", "/agent/action",
          "/safety/events")
#: What every recording says it holds (its ``holds`` metadata), beside the session's own metadata.
HOLDS = ("one device session, device-clock times: the joint commands sent and the encoder, torque and IMU "
         "samples returned at 200 Hz (/exo/commands, /exo/samples), the controller's interaction estimates "
         "(/controller/estimate), the agent's actions and E_eff (/agent/action), the supervisor's events and "
         "status (/safety/events, /exo/status); no key material")
_SCHEMA = json.dumps({"type": "object"}).encode()
_FORBIDDEN = ("key", "secret", "password", "token", "psk")
_KEY_SHAPED = re.compile(r"[0-9a-f]{64}")


def _dumps(payload: dict) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def _holds_key_material(value: str, secrets: tuple[bytes, ...]) -> bool:
    """Whether ``value`` holds one of ``secrets`` (as hex or as text) or anything shaped like a key:
    a run of 64 or more hex digits (a 32-byte key written out)."""
    low = value.lower()
    if _KEY_SHAPED.search(low):
        return True
    return any(k.hex() in low or (k and k.decode("latin-1") in value) for k in secrets)


class SessionRecorder:
    """One session's MCAP file. ``metadata`` maps names to strings; a name that looks like a secret,
    or a value that holds key material (one of ``secrets`` — pass the session's pre-shared key — as
    hex or raw, or any key-shaped hex run), is refused: a key never goes into a recording."""

    def __init__(self, path: str | Path, metadata: dict[str, str], secrets: tuple[bytes, ...] = ()) -> None:
        for name, value in metadata.items():
            if any(word in name.lower() for word in _FORBIDDEN):
                raise ValueError(f"recording metadata may not hold secrets ({name!r})")
            if not isinstance(value, str):
                raise ValueError(f"recording metadata values are strings ({name!r} is {type(value).__name__})")
            if _holds_key_material(value, tuple(secrets)):
                raise ValueError(f"recording metadata may not hold key material (the value of {name!r})")
        self.path = Path(path)
        self._file = open(self.path, "wb")  # noqa: SIM115  (closed by close())
        # chunks uncompressed: the same messages always give the same bytes
        self._writer = Writer(self._file, compression=CompressionType.NONE)
        self._writer.start(profile="exo-hri-bench", library=f"exo-hri-bench {__version__}")
        schema = self._writer.register_schema("exo_hri_bench.json", "jsonschema", _SCHEMA)
        self._channels = {topic: self._writer.register_channel(topic, "json", schema) for topic in TOPICS}
        self._sequence = dict.fromkeys(TOPICS, 0)
        self._writer.add_metadata("session", {"package": __version__, "holds": HOLDS, **metadata})

    def write(self, topic: str, t_s: float, payload: dict[str, Any]) -> None:
        """One message on ``topic`` at device time ``t_s``."""
        if topic not in self._channels:
            raise ValueError(f"unknown topic {topic!r}; topics: {TOPICS}")
        log_time = max(0, round(float(t_s) * 1e9))
        self._writer.add_message(self._channels[topic], log_time, _dumps(payload), log_time,
                                 sequence=self._sequence[topic])
        self._sequence[topic] += 1

    def close(self) -> None:
        self._writer.finish()
        self._file.close()

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RecordingDevice:
    """An ExoDevice that records every block call of the device it wraps; everything else (a simulated
    device's ``drive``, ``truth``, ``reset``) passes through."""

    def __init__(self, device, recorder: SessionRecorder) -> None:
        object.__setattr__(self, "_device", device)
        object.__setattr__(self, "_recorder", recorder)

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t, values = self._device.exchange(joint_targets)
        start = float(t[0])
        self._recorder.write("/exo/commands", start, {"targets": np.asarray(joint_targets, float).tolist()})
        self._recorder.write("/exo/samples", start, {"t": t.tolist(), "values": values.tolist()})
        return t, values

    def __getattr__(self, name):
        return getattr(self._device, name)

    def __setattr__(self, name, value) -> None:
        setattr(self._device, name, value)


def read_topic(path: str | Path, topic: str) -> list[tuple[int, dict]]:
    """(log time in ns, payload) of every message on ``topic``, in log-time order."""
    with open(path, "rb") as f:
        return [(m.log_time, json.loads(m.data)) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def read_metadata(path: str | Path) -> dict[str, str]:
    with open(path, "rb") as f:
        return {k: v for rec in make_reader(f).iter_metadata() for k, v in rec.metadata.items()}


class ReplayExo:
    """An ExoDevice serving a recording: each :meth:`exchange` returns the next recorded block of
    samples (its length must match). ``max_command_deviation`` is the largest |command − recorded
    command| seen (rad): 0 when the controller replays the session exactly."""

    def __init__(self, path: str | Path, rate_hz: float = 200.0) -> None:
        self._samples = [p for _, p in read_topic(path, "/exo/samples")]
        self._commands = [p for _, p in read_topic(path, "/exo/commands")]
        if not self._samples:
            raise ValueError(f"{path}: no samples recorded on /exo/samples")
        self.rate_hz = float(rate_hz)
        self._next = 0
        self._last: tuple[float, np.ndarray] | None = None
        self.max_command_deviation = 0.0

    @property
    def remaining(self) -> int:
        """Recorded blocks not served yet."""
        return len(self._samples) - self._next

    def now(self) -> float:
        return self._last[0] if self._last is not None else 0.0

    def read(self) -> SensorSample:
        if self._last is None:
            raise RuntimeError("ReplayExo.read before the first exchange")
        out = SensorSample.__new__(SensorSample)
        out.t, out.values = self._last
        return out

    def write(self, joint_targets: np.ndarray) -> None:
        self.exchange(np.asarray(joint_targets, float)[None])

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._next >= len(self._samples):
            raise EOFError("the recording has no more samples")
        block = self._samples[self._next]
        t, values = np.array(block["t"], float), np.array(block["values"], float)
        if len(joint_targets) != len(t):
            raise ValueError(f"block {self._next} of the recording has {len(t)} samples; asked for "
                             f"{len(joint_targets)}")
        if self._next < len(self._commands):
            recorded = np.array(self._commands[self._next]["targets"], float)
            dev = float(np.max(np.abs(np.asarray(joint_targets, float) - recorded)))
            self.max_command_deviation = max(self.max_command_deviation, dev)
        self._next += 1
        self._last = (float(t[-1]), values[-1])
        return t, values


def export_csv(path: str | Path, out_dir: str | Path) -> list[Path]:
    """One CSV per recorded topic (``log_time_ns`` and the payload's fields, lists spread over
    columns ``name_0``, ``name_1``…; a block of samples one row per sample)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for topic in TOPICS:
        messages = read_topic(path, topic)
        if not messages:
            continue
        rows = []
        for log_time, payload in messages:
            per_row = [payload] if topic != "/exo/samples" else [
                {"t": t, "values": v} for t, v in zip(payload["t"], payload["values"], strict=True)]
            if topic == "/exo/commands":
                per_row = [{"targets": row} for row in payload["targets"]]
            for p in per_row:
                flat: dict[str, Any] = {"log_time_ns": log_time}
                for k, v in sorted(p.items()):
                    if isinstance(v, list):
                        flat.update({f"{k}_{i}": x for i, x in enumerate(np.ravel(v).tolist())})
                    else:
                        flat[k] = v
                rows.append(flat)
        target = out_dir / (topic.strip("/").replace("/", "_") + ".csv")
        with open(target, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        written.append(target)
    return written
