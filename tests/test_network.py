"""The networked device (issue 19): the host's NetworkExo, the emulated Indego's endpoint and the UDP
server — lockstep parity with the in-process episode, the watchdog over the wire, a lossy jittery
link, hostile packets, the lifecycle."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from exo_hri_bench.control.episode import Episode, LoopConfig
from exo_hri_bench.deploy.validate import _Monitor
from exo_hri_bench.device import wire
from exo_hri_bench.device.faults import LinkFaults
from exo_hri_bench.device.network import DeviceError, DirectTransport, NetworkExo, UdpTransport, serve
from exo_hri_bench.device.supervisor import State
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.simulator.device import simulated_device
from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits
from exo_hri_bench.simulator.link import LoopLink
from exo_hri_bench.specs.taskspec import load_task

PSK = bytes(range(32))
SPEC = load_task("weak_muscle")


def _loop(**config) -> Episode:
    return Episode(make_physics(SceneConfig(user=SPEC.user.body)), SPEC.user, LoopConfig(**config),
                      SPEC.reward_config())


def _episode(loop: Episode, schedule=(1.7, 2.0), segment_s=1.5, seed=3, gain=2.0) -> dict:
    loop.reset(schedule, segment_s, np.random.default_rng(seed))
    while not loop.done:
        loop.run_agent_period(loop.energy_used * gain)
    return loop.record()


@pytest.fixture(scope="module")
def reference() -> dict:
    return _episode(_loop())


@pytest.mark.slow
@pytest.mark.parametrize("transport", ["direct", "udp"])
def test_lockstep_over_the_wire_equals_the_in_process_episode_bit_for_bit(reference, transport):
    loop = _loop()
    with LoopLink(loop, PSK, transport=transport) as link:
        record = _episode(loop)
        status = link.endpoint.status()
    assert set(record) == set(reference)
    for channel, values in reference.items():
        assert np.array_equal(record[channel], values), channel
    assert status["state"] == "active" and status["ticks"] == len(reference["t"]) + 400  # + the 2 s warm-up
    assert sum(status["interventions"].values()) == 0


def test_the_parity_check_can_fail(reference):
    """One command changed by a nanoradian on the device side changes the episode."""
    loop = _loop()
    with LoopLink(loop, PSK) as link:
        original = link.endpoint._command
        count = [0]

        def nudged(cmd):
            count[0] += 1
            if count[0] == 300:
                cmd = wire.CommandPacket(cmd.answers, cmd.mode, (cmd.targets[0] + 1e-9, *cmd.targets[1:]))
            original(cmd)

        link.endpoint._command = nudged
        record = _episode(loop)
    assert not np.array_equal(record["tau_hri_est"], reference["tau_hri_est"])


def _armed(lockstep: bool = True):
    """An endpoint around a fresh simulated device, a NetworkExo to it (direct transport), armed."""
    loop = _loop(warmup_s=0.0)
    link = LoopLink(loop, PSK)
    q, v = loop.controller.reset()
    loop.device.begin_episode(q, v, loop.cpg.state.omega, np.random.default_rng(0))
    link.exo.drive([loop.cpg.state.omega] * 20, None, 0.0)
    link.exo.arm()
    return loop, link, q


def test_the_watchdog_holds_within_ten_periods_of_the_last_command_and_latches():
    loop, link, q = _armed()
    ep, exo = link.endpoint, link.exo
    exo.exchange(np.repeat(q[None], 15, axis=0))  # commands at ticks 0..14
    k = ep.counts["ticks"]
    held_at = None
    for _ in range(15):
        exo.idle(1)
        if held_at is None and ep.supervisor.state is State.HOLD:
            held_at = ep.counts["ticks"]
    assert held_at is not None and abs(held_at - (k + 10)) <= 1, (held_at, k)
    assert ep.supervisor.fault_code == "watchdog_command"
    posture = ep.supervisor._hold_at.copy()
    exo.exchange(np.repeat((q + 0.05)[None], 10, axis=0))  # the controller is back: ignored until re-armed
    assert ep.supervisor.state is State.HOLD and ep.supervisor.counts["refused_inactive"] >= 10
    np.testing.assert_array_equal(loop.physics.data.ctrl[loop.physics.indices.motors], posture)
    exo.clear_fault()
    exo.activate()
    exo.exchange(np.repeat(loop.physics.exo_joint_angles()[None], 3, axis=0))
    assert ep.supervisor.state is State.ACTIVE
    link.close()


def test_commands_are_refused_unless_active_and_status_reports_the_device():
    loop, link, q = _armed()
    ep, exo = link.endpoint, link.exo
    exo.deactivate()
    before = ep.supervisor.counts["refused_inactive"]
    exo.exchange(np.repeat((q + 0.1)[None], 5, axis=0))
    assert ep.supervisor.counts["refused_inactive"] == before + 5
    assert not np.any(loop.physics.data.ctrl[loop.physics.indices.motors] == q + 0.1)
    st = exo.status()
    assert st["state"] == "inactive" and st["fault"] is None and st["samples_received"] == 5
    assert st["sample_sequence"] > 0 and st["sample_age_s"] == pytest.approx(0.005)
    with pytest.raises(DeviceError, match="refused configure"):
        exo.configure()  # only from unconfigured
    exo.activate()
    assert exo.status()["state"] == "active"
    link.close()


def test_a_nan_command_faults_and_is_never_applied():
    loop, link, q = _armed()
    exo, ep = link.exo, link.endpoint
    exo.exchange(q[None])
    exo.exchange(np.array([[q[0], np.nan, q[2], q[3]]]))
    assert ep.supervisor.state is State.FAULT and ep.supervisor.fault_code == "non_finite_command"
    assert np.all(np.isfinite(loop.physics.data.ctrl))
    assert exo.status()["fault"] == "non_finite_command"
    link.close()


@pytest.mark.slow
def test_a_lossy_jittery_link_for_60_s_applies_no_stale_or_over_limit_command():
    loop = _loop()
    faults = LinkFaults(loss=0.2, delay_s=0.010, jitter_s=0.030)
    with LoopLink(loop, PSK, faults=faults, fault_seed=4) as link:
        monitor = _Monitor(link.endpoint)
        times = []
        update = loop.controller.estimator.update_block

        def watched(t, values):
            times.extend(np.asarray(t).tolist())
            return update(t, values)

        loop.controller.estimator.update_block = watched
        _episode(loop, schedule=(1.7, 2.0, 1.8), segment_s=20.0, gain=1.0)
        status, host = link.endpoint.status(), link.exo.status()
    assert loop.tick == loop.n_ticks and loop.physics_error is None
    assert monitor.over_limit == 0 and monitor.stale_applied == 0
    assert np.all(np.diff(times) > 0)  # the estimator never sees time repeat or go backwards
    assert status["stale"] > 0 and status["rejected"]["replayed"] > 0  # late and reordered commands dropped
    assert host["samples_missed"] > 0.15 * host["samples_received"]


@pytest.mark.slow
def test_a_short_loss_keeps_the_device_active_and_the_estimator_fed():
    loop = _loop()
    with LoopLink(loop, PSK, faults=LinkFaults(loss=0.05), fault_seed=1) as link:
        _episode(loop)
        status = link.endpoint.status()
    assert status["state"] == "active" and status["periods_without_command"] > 0
    assert loop.controller_error is None and loop.physics_error is None


def test_thousands_of_hostile_packets_never_raise_and_the_session_goes_on():
    loop, link, q = _armed()
    ep, exo = link.endpoint, link.exo
    rng = np.random.default_rng(0)
    good = wire.encode(wire.COMMAND, ep.session, 10**18, 0.0, (0, 0, *q.tolist()), ep._key)
    for i in range(3000):
        kind = i % 4
        if kind == 0:
            data = os.urandom(int(rng.integers(0, 400)))
        elif kind == 1:
            b = bytearray(good)
            for j in rng.integers(0, len(b), int(rng.integers(1, 4))):
                b[j] ^= int(rng.integers(1, 256))
            data = bytes(b)
        elif kind == 2:
            data = good[: int(rng.integers(0, len(good)))]
        else:  # a well-formed packet of a random type under the wrong key
            t = int(rng.integers(0, 12))
            data = bytes(wire.SIZES.get(t, 80))
        assert ep.handle(data) == [] or data[6:7] == bytes([wire.HELLO])
    assert sum(ep.status()["rejected"].values()) + ep.counts["no_session"] > 2000
    exo.exchange(np.repeat(q[None], 3, axis=0))
    assert ep.supervisor.state is State.ACTIVE
    link.close()


def test_authenticated_but_malformed_world_and_episode_packets_are_rejected():
    loop, link, q = _armed()
    ep = link.endpoint
    bad_world = wire.encode(wire.WORLD, ep.session, 2**62, 0.0, (0, 1.0, 0.0, *[0.0] * wire.WORLD_PERIODS), ep._key)
    nan_episode = wire.encode(wire.EPISODE, ep.session, 2**62, 0.0, (1, np.nan, *[0.0] * 8), ep._key)
    assert ep.handle(bad_world) == [] and ep.handle(nan_episode) == []
    assert ep.status()["rejected"]["malformed"] == 2
    link.close()


@pytest.mark.slow
def test_a_wrong_key_gets_no_session_and_a_new_session_locks_out_the_old_one():
    loop = _loop(warmup_s=0.0)
    device = loop.device
    ep = DeviceEndpoint(device, device_limits(device), PSK)
    with pytest.raises(DeviceError, match="no WELCOME"):
        NetworkExo(DirectTransport(ep), bytes(32)).connect()
    assert ep._hello.rejected["bad_tag"] == 1 and ep.session == 0
    first = NetworkExo(DirectTransport(ep), PSK)
    first.connect()
    old_packet = wire.encode(wire.CONTROL, first.session, first._next(), 0.0, (wire.STATUS_REQUEST, 0), first._key)
    second = NetworkExo(DirectTransport(ep), PSK)
    second.connect()
    assert second.session == first.session + 1
    assert ep.handle(old_packet) == [] and ep.status()["rejected"]["old_session"] == 1  # checked with its own key


def test_a_standalone_server_walks_a_host_over_udp_in_lockstep():
    """`device serve` + `device connect`: EPISODE and WORLD packets drive the emulator."""
    from exo_hri_bench.deploy.host import run_host

    device = simulated_device(make_physics(SceneConfig(user=SPEC.user.body)), SPEC.user, LoopConfig().sensor_config())
    ep = DeviceEndpoint(device, device_limits(device), PSK)
    ports, ready, stop = [], threading.Event(), threading.Event()
    thread = threading.Thread(target=serve, args=(ep, 0), daemon=True,
                              kwargs={"stop": stop.is_set, "on_bound": lambda p: (ports.append(p), ready.set())})
    thread.start()
    assert ready.wait(5)
    exo = NetworkExo(UdpTransport(ports[0]), PSK)
    exo.connect()
    res = run_host(exo, "weak_muscle", seconds=1.0, warmup_s=0.5)
    exo.close()
    stop.set()
    thread.join(5)
    assert len(res["omega"]) == 10 and res["status"]["state"] == "active"
    assert res["status"]["samples_received"] == 300 and res["status"]["samples_missed"] == 0
    assert ep.counts["ticks"] == 300 and all(np.isfinite(res["energy"]))


@pytest.mark.slow
def test_a_realtime_server_paces_the_host_at_the_sensor_rate():
    from exo_hri_bench.deploy.host import run_host

    device = simulated_device(make_physics(SceneConfig(user=SPEC.user.body)), SPEC.user, LoopConfig().sensor_config())
    ep = DeviceEndpoint(device, device_limits(device), PSK, lockstep=False)
    ports, ready, result = [], threading.Event(), {}
    thread = threading.Thread(target=lambda: result.update(serve(
        ep, 0, duration_s=2.5, on_bound=lambda p: (ports.append(p), ready.set()))), daemon=True)
    thread.start()
    assert ready.wait(5)
    exo = NetworkExo(UdpTransport(ports[0]), PSK, lockstep=False, sample_timeout_s=0.05)
    exo.connect()
    res = run_host(exo, "weak_muscle", seconds=0.5, warmup_s=0.2)
    exo.close()
    thread.join(5)
    assert len(res["omega"]) == 5 and res["status"]["samples_received"] > 0
    assert result["periods"] > 0 and len(result["lateness_s"]) == result["periods"]


@pytest.mark.slow
def test_the_device_benchmark_runs_against_a_server_process():
    from exo_hri_bench.deploy.bench import bench_device

    res = bench_device(watchdog_runs=3, round_trips=50)
    assert res["watchdog_runs_held"] == "3/3" and res["rtt_period_s"]["n"] == 50
    # the watchdog's 10 periods, counted in packets after the last command's answer (+1: a STATUS);
    # realtime, so on a loaded host the last command may land a period or two late (the exact count
    # is the lockstep test's: test_the_watchdog_holds_within_ten_periods_of_the_last_command_and_latches)
    assert 11 <= res["watchdog_trip_packets_after_last_command"]["p50"] <= 13
    assert 0 < res["hmac_share_of_packet"] < 1 and res["supervisor_step_s"] > 0
