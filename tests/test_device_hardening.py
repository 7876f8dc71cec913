"""The device link fails safe (issue 31): a host that goes silent before any WORLD, junk that must
not feed the silence watchdog, a second host that tries to take over, counters across sessions,
HELLO freshness without host clocks, the connect command's errors, key files that are not files,
key material in recordings, a diverged emulator."""

from __future__ import annotations

import os
import socket
import threading
import time

import numpy as np
import pytest
from click.testing import CliRunner

from exo_hri_bench.control.episode import LoopConfig
from exo_hri_bench.deploy.cli import connect_cmd, serve_cmd
from exo_hri_bench.deploy.keys import read_key, write_key
from exo_hri_bench.device import wire
from exo_hri_bench.device.network import DeviceError, DirectTransport, NetworkExo, UdpTransport, serve
from exo_hri_bench.device.recording import SessionRecorder
from exo_hri_bench.device.supervisor import State
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.simulator.device import PhysicsDiverged, simulated_device
from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits
from exo_hri_bench.specs.taskspec import load_task

PSK = bytes(range(32))
SPEC = load_task("weak_muscle")


def _endpoint(lockstep: bool = True) -> DeviceEndpoint:
    device = simulated_device(make_physics(SceneConfig(user=SPEC.user.body)), SPEC.user, LoopConfig().sensor_config())
    return DeviceEndpoint(device, device_limits(device), PSK, lockstep=lockstep)


class _Served:
    """``serve`` on 127.0.0.1 in a thread; ``error`` holds what killed it, if anything did."""

    def __init__(self, ep: DeviceEndpoint, **kwargs) -> None:
        self.ep, self.error, self.result = ep, None, None
        self._stop, ready, ports = threading.Event(), threading.Event(), []

        def run():
            try:
                self.result = serve(ep, 0, stop=self._stop.is_set,
                                    on_bound=lambda p: (ports.append(p), ready.set()), **kwargs)
            except BaseException as exc:  # noqa: BLE001  (the test reports it)
                self.error = exc
                ready.set()

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()
        assert ready.wait(5)
        self.port = ports[0] if ports else None

    def close(self) -> None:
        self._stop.set()
        self.thread.join(5)


def _pose(exo: NetworkExo, world: bool = True) -> np.ndarray:
    from exo_hri_bench.control.controller import IcpgController

    config = LoopConfig()
    ctl = IcpgController(SPEC.user.body, config.sensor_config(), config.icpg, floating=exo.n_values == 12)
    q, v = ctl.reset()
    exo.begin_episode(q, v, ctl.cpg.state.omega, 0)
    if world:
        exo.drive([ctl.cpg.state.omega] * 20, None, 0.0)
    exo.arm()
    return q


def _wait(predicate, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def test_a_host_silent_before_its_first_world_leaves_the_server_running_and_holds():
    server = _Served(_endpoint(), silence_s=0.3)
    exo = NetworkExo(UdpTransport(server.port), PSK)
    exo.connect()
    _pose(exo, world=False)  # active, and no WORLD was ever sent
    assert _wait(lambda: server.ep.supervisor.state is State.HOLD, 5.0)
    assert server.thread.is_alive() and server.error is None
    assert server.ep.supervisor.fault_code == "watchdog_command"
    exo.close()
    server.close()


def test_junk_datagrams_do_not_keep_the_silence_watchdog_from_firing():
    server = _Served(_endpoint(), silence_s=0.5)
    exo = NetworkExo(UdpTransport(server.port), PSK)
    exo.connect()
    q = _pose(exo)
    exo.exchange(q[None])
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    held = None
    while time.monotonic() - t0 < 4.0:  # a junk datagram every 0.1 s, no key needed
        junk.sendto(os.urandom(80), ("127.0.0.1", server.port))
        if server.ep.supervisor.state is State.HOLD:
            held = time.monotonic() - t0
            break
        time.sleep(0.1)
    junk.close()
    assert held is not None and held < 2.0, held
    assert server.ep.counts["ticks"] == 1  # the device never ran a period on its own
    exo.close()
    server.close()


def test_a_second_host_cannot_take_over_an_active_session():
    ep = _endpoint()
    first = NetworkExo(DirectTransport(ep), PSK)
    first.connect()
    q = _pose(first)
    second = NetworkExo(DirectTransport(ep), PSK)
    with pytest.raises(DeviceError, match="another host"):
        second.connect()
    assert ep.counts["busy_hello"] == 1 and ep.session == first.session
    first.exchange(np.repeat(q[None], 3, axis=0))
    assert ep.supervisor.state is State.ACTIVE and first.status()["samples_received"] == 3
    first.deactivate()  # once the first host lets go, another may connect, unarmed
    second.connect()
    assert second.session == first.session + 1
    second.status()  # (a STATUS to answer, so the command is fresh and reaches the supervisor)
    second.exchange(q[None])
    assert ep.supervisor.counts["refused_inactive"] == 1  # not applied: it must activate first


def test_counters_survive_a_reconnect_and_an_ended_sessions_packets_are_old_session():
    ep = _endpoint()
    first = NetworkExo(DirectTransport(ep), PSK)
    first.connect()
    for _ in range(5):
        ep.handle(os.urandom(wire.SIZES[wire.COMMAND]))  # junk: bad_magic
    old = wire.encode(wire.CONTROL, first.session, first._next(), 0.0, (wire.STATUS_REQUEST, 0), first._key)
    before = ep.status()["rejected"]
    second = NetworkExo(DirectTransport(ep), PSK)
    second.connect()
    assert ep.status()["rejected"] == before  # not reset by the new session
    assert ep.handle(old) == []
    after = ep.status()["rejected"]
    assert after["old_session"] == 1 and after["bad_tag"] == before["bad_tag"]


def test_lost_commands_are_counted_per_session():
    ep = _endpoint()
    first = NetworkExo(DirectTransport(ep), PSK)
    first.connect()
    _pose(first)
    first.idle(5)
    assert first.status()["lost_commands"] == 5
    first.stop()
    second = NetworkExo(DirectTransport(ep), PSK)
    second.connect()
    assert second.status()["lost_commands"] == 0 and ep.counts["periods_without_command"] == 5


def test_hello_freshness_needs_no_host_clock_and_no_sequence_can_lock_hosts_out():
    ep = _endpoint()
    hog = NetworkExo(DirectTransport(ep), PSK)
    hog._sequence = 2**64 - 2  # a key holder's HELLO with the largest sequence number
    hog.connect()
    behind = NetworkExo(DirectTransport(ep), PSK)
    behind._sequence -= 60 * 10**9  # a host whose clock is 60 s behind
    behind.connect()
    assert behind.session == hog.session + 1
    hello = wire.encode(wire.HELLO, 0, 1, 0.0, (b"n" * 16,), PSK)
    assert len(ep.handle(hello)) == 1
    assert ep.handle(hello) == [] and ep.status()["rejected"]["replayed"] == 1  # the same nonce again


def test_a_diverged_emulator_answers_advance_with_its_fault():
    ep = _endpoint()
    exo = NetworkExo(DirectTransport(ep), PSK)
    exo.connect()
    q = _pose(exo)
    exo.exchange(q[None])

    def diverge(target):
        raise PhysicsDiverged("the simulated physics diverged (test)")

    ep.device.step_sample = diverge
    with pytest.raises(DeviceError, match="physics_diverged"):
        exo.exchange(q[None])
    st = exo.status()
    assert st["state"] == "fault" and st["fault"] == "physics_diverged"


def test_a_lockstep_host_against_a_realtime_server_is_told_so():
    server = _Served(_endpoint(lockstep=False), duration_s=10.0)
    exo = NetworkExo(UdpTransport(server.port), PSK, reply_timeout_s=2.0)
    exo.connect()
    with pytest.raises(DeviceError, match="realtime"):  # (a realtime SENSOR may come first: within a few periods)
        q = _pose(exo)
        for _ in range(50):
            exo.exchange(q[None])
    exo.close()
    server.close()


def test_a_realtime_host_against_a_lockstep_server_gives_up_with_a_reason():
    server = _Served(_endpoint(lockstep=True))
    exo = NetworkExo(UdpTransport(server.port), PSK, lockstep=False, no_sample_limit_s=0.3)
    exo.connect()
    q = _pose(exo)
    with pytest.raises(DeviceError, match="lockstep"):
        for _ in range(200):
            exo.exchange(q[None])
    exo.close()
    server.close()


def _key_file(tmp_path, key: bytes | None = None):
    if key is None:
        return str(write_key(tmp_path / "k.key"))
    path = tmp_path / "psk.key"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return str(path)


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("args, message", [
    (["--e-eff", "nan"], "not a finite number"),
    (["--seconds", "nan"], "not a finite number"),
])
def test_connect_refuses_non_finite_numbers(tmp_path, args, message):
    res = CliRunner().invoke(connect_cmd, ["--port", "9", "--key-file", _key_file(tmp_path), *args])
    assert res.exit_code == 2 and message in res.output


def test_serve_refuses_a_nan_duration(tmp_path):
    res = CliRunner().invoke(serve_cmd, ["--port", "9", "--key-file", _key_file(tmp_path), "--duration", "nan"])
    assert res.exit_code == 2 and "not a finite number" in res.output


@pytest.mark.slow
def test_connect_to_no_server_is_a_clear_error(tmp_path):
    res = CliRunner().invoke(connect_cmd, ["--port", str(_free_port()), "--key-file", _key_file(tmp_path),
                                           "--seconds", "0.5"])
    assert res.exit_code == 2 and "error:" in res.output and "Traceback" not in res.output
    assert not isinstance(res.exception, ConnectionError)


def test_a_server_that_dies_mid_session_is_a_device_error():
    server = _Served(_endpoint())
    exo = NetworkExo(UdpTransport(server.port), PSK, reply_timeout_s=0.3)
    exo.connect()
    q = _pose(exo)
    exo.exchange(q[None])
    server.close()  # the server is gone: its port is closed
    with pytest.raises(DeviceError):
        for _ in range(5):
            exo.exchange(q[None])
    exo.close()


@pytest.mark.slow
def test_connect_in_the_wrong_mode_exits_non_zero(tmp_path):
    server = _Served(_endpoint(lockstep=True))
    try:
        res = CliRunner().invoke(connect_cmd, ["--port", str(server.port), "--key-file", _key_file(tmp_path, PSK),
                                               "--realtime", "--seconds", "0.5"])
    finally:
        server.close()
    assert res.exit_code in (1, 2) and "lockstep" in res.output


@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "/dev/urandom", "folder"])
def test_a_key_file_that_is_not_a_file_is_refused_before_reading(tmp_path, special):
    if special == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)
    elif special == "folder":
        path = tmp_path
    else:
        path = special
    out: list = []
    t = threading.Thread(target=lambda: out.append(_read(path)), daemon=True)
    t.start()
    t.join(10.0)
    assert not t.is_alive(), "read_key blocked"
    assert isinstance(out[0], ValueError) and "not a regular file" in str(out[0])


def _read(path):
    try:
        return read_key(path)
    except ValueError as exc:
        return exc


def test_a_recording_refuses_key_material_in_metadata_values(tmp_path):
    for value in (PSK.hex(), f"psk={PSK.hex()}", "ab" * 32):
        with pytest.raises(ValueError, match="key material"):
            SessionRecorder(tmp_path / "s.mcap", {"note": value}, secrets=(PSK,))
    with pytest.raises(ValueError, match="secrets"):
        SessionRecorder(tmp_path / "s.mcap", {"psk": "x"})
    SessionRecorder(tmp_path / "s.mcap", {"commit": "a" * 40}, secrets=(PSK,)).close()


def test_serve_reports_progress_while_it_serves():
    lines = []
    server = _Served(_endpoint(), on_status=lambda t, st: lines.append((t, st["state"])), status_every_s=0.2)
    time.sleep(0.7)
    server.close()
    assert len(lines) >= 2 and all(state == "unconfigured" for _, state in lines)


def test_the_wearers_desired_gait_stays_on_the_emulator():
    """`device serve` keeps the task's schedule on its side; the host's WORLD packets carry none, and
    the simulated wearer still gets the schedule once the warm-up is over."""
    from exo_hri_bench.control.episode import scheduled_frequency
    from exo_hri_bench.deploy.host import WARMUP_S, run_host, task_intent

    ep = _endpoint()
    ep.intent = task_intent("weak_muscle")
    felt = []
    drive = ep.device.drive
    ep.device.drive = lambda omega, desired, belt: (felt.append((ep.device.now(), desired)), drive(omega, desired,
                                                                                                    belt))[1]
    server = _Served(ep)
    exo = NetworkExo(UdpTransport(server.port), PSK)
    sent = []
    send = exo.transport.send
    exo.transport.send = lambda data: (sent.append(bytes(data)), send(data))[1]
    exo.connect()
    run_host(exo, "weak_muscle", seconds=0.5)
    exo.close()
    server.close()
    worlds = [wire.Receiver(exo._key, exo.session, (wire.WORLD,)).receive(d) for d in sent if d[6] == wire.WORLD]
    assert worlds and all(w is not None and w[1].omega_desired is None for w in worlds)  # nothing on the wire
    walking = [d for t, d in felt if t >= WARMUP_S + 1e-9]
    assert walking and all(d == scheduled_frequency(SPEC.test_schedule, SPEC.segment_s, 0.0) for d in walking)
    assert all(d is None for t, d in felt if t < WARMUP_S - 1e-9)


@pytest.mark.slow
def test_a_realtime_flood_is_counted_and_the_clock_goes_on():
    ep = _endpoint(lockstep=False)
    server = _Served(ep, duration_s=1.0)
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    sent = 0
    while time.monotonic() - t0 < 0.4:
        junk.sendto(os.urandom(120), ("127.0.0.1", server.port))
        sent += 1
    junk.close()
    server.thread.join(10)
    res = server.result
    assert res is not None and res["periods"] >= 100  # 200 Hz for 1 s, however late under load
    # every datagram handled is counted: without a session, or (one in 256 looks like a HELLO) rejected
    assert res["datagrams"] == res["no_session"] + sum(res["rejected"].values()) and 0 < res["datagrams"] <= sent
    assert len(res["lateness_s"]) == res["periods"] and 0 <= res["late_periods"] <= res["periods"]


def test_the_docs_device_files_are_ignored_by_git():
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    names = ["indego.key", "session.mcap", "session_csv/session.csv", "runs/x/failing-parity.mcap"]
    out = subprocess.run(["git", "check-ignore", *names], cwd=root, capture_output=True, text=True).stdout.split()
    assert out == names


def test_a_realtime_host_silent_before_any_world_does_not_hold_the_device_forever():
    """Realtime with no WORLD runs no period, so no watchdog: the silence rule holds the exo, and
    another host may then connect."""
    server = _Served(_endpoint(lockstep=False), duration_s=20.0, silence_s=0.5)
    exo = NetworkExo(UdpTransport(server.port), PSK, lockstep=False, reply_timeout_s=2.0)
    exo.connect()
    _pose(exo, world=False)
    assert _wait(lambda: server.ep.supervisor.state is State.HOLD, 5.0)
    other = NetworkExo(UdpTransport(server.port), PSK, lockstep=False, reply_timeout_s=2.0)
    other.connect()
    assert other.session == exo.session + 1
    exo.close()
    other.close()
    server.close()
