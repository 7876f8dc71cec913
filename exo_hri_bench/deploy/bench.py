"""``exo-hri-bench bench device``: the device path's numbers, measured on this machine in one run.

* round trips over loopback UDP to a server in another process: a STATUS request (the protocol
  alone) and an ADVANCE (one period of the full plant), p50 / p99;
* the periods per second a lockstep server sustains when the host asks as fast as it can (its
  capacity), and a realtime server's lateness at 200 Hz with the host commanding it;
* the HMAC's cost per packet, as a share of encoding and checking one;
* the supervisor's cost per period, as a share of the plant's period;
* the watchdog's trip latency over realtime runs: from the last command to the first SENSOR that
  reports HOLD, in device periods and wall time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exo_hri_bench.device import wire
from exo_hri_bench.device.supervisor import State


def _percentiles(x) -> dict:
    x = np.asarray(x, float)
    return {"p50": float(np.median(x)), "p99": float(np.percentile(x, 99)), "n": int(len(x))}


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Server:
    """``exo-hri-bench device serve`` in a child process."""

    def __init__(self, key_file: Path, lockstep: bool, duration_s: float) -> None:
        self.port = _free_port()
        cmd = [sys.executable, "-m", "exo_hri_bench.cli", "device", "serve", "--port", str(self.port),
               "--key-file", str(key_file), "--lockstep" if lockstep else "--realtime", "--duration", str(duration_s)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # ready when it says so on stderr
        line = self.proc.stderr.readline()
        if "serving" not in line:
            self.proc.kill()
            raise RuntimeError(f"the device server did not start: {line}{self.proc.stderr.read()}")

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait(10)


def _connect(port: int, key: bytes, lockstep: bool):
    from exo_hri_bench.device.network import NetworkExo, UdpTransport

    exo = NetworkExo(UdpTransport(port), key, lockstep=lockstep, reply_timeout_s=5.0, sample_timeout_s=0.05)
    exo.connect()
    return exo


def _pose(exo, seed: int = 0) -> tuple[np.ndarray, float]:
    from exo_hri_bench.control.controller import IcpgController
    from exo_hri_bench.control.episode import LoopConfig
    from exo_hri_bench.specs.taskspec import load_task

    spec, config = load_task("weak_muscle"), LoopConfig()
    ctl = IcpgController(spec.user.body, config.sensor_config(), config.icpg, floating=True)
    q, v = ctl.reset()
    exo.begin_episode(q, v, ctl.cpg.state.omega, seed)
    exo.drive([ctl.cpg.state.omega] * 20, None, 0.0)
    exo.arm()
    return q, ctl.cpg.state.omega


def bench_device(watchdog_runs: int = 100, round_trips: int = 2000) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        from exo_hri_bench.deploy.keys import read_key, write_key

        key_file = write_key(Path(tmp) / "key")
        key = read_key(key_file)
        # lockstep: round trips and capacity
        server = _Server(key_file, lockstep=True, duration_s=600)
        try:
            exo = _connect(server.port, key, True)
            q, omega = _pose(exo)
            status_rtt, advance_rtt = [], []
            for _ in range(round_trips):
                t0 = time.perf_counter()
                exo.status()
                status_rtt.append(time.perf_counter() - t0)
            for i in range(round_trips):
                if i % 20 == 0:
                    exo.drive([omega] * 20, None, 0.0)
                t0 = time.perf_counter()
                exo.exchange(q[None])
                advance_rtt.append(time.perf_counter() - t0)
            out["rtt_status_s"] = _percentiles(status_rtt)
            out["rtt_period_s"] = _percentiles(advance_rtt)
            out["lockstep_capacity_periods_per_s"] = float(1.0 / np.median(advance_rtt))
            exo.close()
        finally:
            server.close()
        # realtime: lateness at 200 Hz while commanded, and the watchdog
        server = _Server(key_file, lockstep=False, duration_s=600)
        try:
            exo = _connect(server.port, key, False)
            q, omega = _pose(exo)
            got = 0
            t0 = time.perf_counter()
            for i in range(400):  # 2 s at 200 Hz
                if i % 20 == 0:
                    exo.drive([omega] * 20, None, 0.0)
                got += len(exo.exchange(q[None])[0])
            elapsed = time.perf_counter() - t0
            out["realtime_samples_per_s"] = got / elapsed
            trips_periods, trips_wall = [], []
            for _ in range(watchdog_runs):
                exo.arm()
                exo.drive([omega] * 20, None, 0.0)
                for _ in range(20):
                    exo.exchange(q[None])
                last_cmd_seq = exo.status()["sample_sequence"]
                held = exo.wait_for(State.HOLD, 0.5)  # the host stops commanding now
                if held is not None:
                    trips_wall.append(held[0])
                    trips_periods.append(held[1] - last_cmd_seq)
            out["watchdog_trip_wall_s"] = _percentiles(trips_wall) if trips_wall else None
            out["watchdog_trip_packets_after_last_command"] = _percentiles(trips_periods) if trips_periods else None
            out["watchdog_runs_held"] = f"{len(trips_wall)}/{watchdog_runs}"
            exo.close()
        finally:
            server.close()
    out.update(_hmac_cost())
    out.update(_supervisor_cost())
    out["cpu_count"] = os.cpu_count()
    return out


def _hmac_cost(n: int = 20000) -> dict:
    key = bytes(range(32))
    body = wire.sensor_body(wire.SensorPacket(0.1, 1, 2, 0, 0, (0.1,) * 4, (1.0,) * 4, (0.0,) * 4))
    rx = wire.Receiver(key, 1, (wire.SENSOR,))
    t0 = time.perf_counter()
    for i in range(n):
        rx.receive(wire.encode(wire.SENSOR, 1, i, 0.0, body, key))
    full = (time.perf_counter() - t0) / n
    import hashlib
    import hmac

    raw = wire.encode(wire.SENSOR, 1, 1, 0.0, body, key)[:-wire.TAG_BYTES]
    t0 = time.perf_counter()
    for _ in range(n):
        hmac.compare_digest(hmac.new(key, raw, hashlib.sha256).digest(), hmac.new(key, raw, hashlib.sha256).digest())
    tags = (time.perf_counter() - t0) / n
    return {"packet_encode_and_check_s": full, "hmac_share_of_packet": tags / full}


def _supervisor_cost(periods: int = 2000) -> dict:
    from exo_hri_bench.control.episode import Episode, LoopConfig
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.device.supervisor import SafetySupervisor
    from exo_hri_bench.model.physics import make_physics
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.simulator.endpoint import device_limits
    from exo_hri_bench.specs.taskspec import load_task

    spec = load_task("weak_muscle")
    loop = Episode(make_physics(SceneConfig(user=spec.user.body)), spec.user, LoopConfig(warmup_s=0.0),
                   spec.reward_config())
    t0 = time.perf_counter()
    run_episode(loop, lambda obs, info: obs[0], 0, {"schedule": (2.0,), "segment_s": periods * loop.dt})  # ACPG
    plant_period = (time.perf_counter() - t0) / periods
    targets = loop.record()["exo_q_ref"]
    sup = SafetySupervisor(device_limits(loop.device), loop.dt)
    sup.configure()
    sup.activate(targets[0])
    q, v = targets[0].copy(), np.zeros(4)
    t0 = time.perf_counter()
    for k, target in enumerate(targets):
        sup.step(k * loop.dt, q, v, target)
    step = (time.perf_counter() - t0) / len(targets)
    return {"supervisor_step_s": step, "supervisor_share_of_in_process_period": step / plant_period}
