"""Split mode: the controller's 200 Hz loop on the (emulated) device, E_eff and the observation over
the wire. In lockstep with nothing lost it is the in-process episode bit for bit; the device keeps the
last E_eff for the grace period, then holds; it refuses position commands; and it walks through a
link of 30 ms one-way latency, 0–30 ms jitter and 20 % loss with no supervisor stop."""

from __future__ import annotations

import numpy as np
import pytest

from exo_hri_bench.control.runner import run_episode
from exo_hri_bench.deploy.split import SplitLink
from exo_hri_bench.device import wire
from exo_hri_bench.device.faults import LinkFaults
from exo_hri_bench.device.supervisor import STATES
from exo_hri_bench.envs.indego import IndegoEnv
from exo_hri_bench.simulator.split import GRACE_S

PSK = bytes(range(32))


class Steps:
    """Every step's observation and reward."""

    def __init__(self) -> None:
        self.obs, self.rewards = [], []

    def on_step(self, obs, reward, info) -> None:
        self.obs.append(np.array(obs))
        self.rewards.append(reward)


def _acpg(env):
    amap = env.action_map
    return lambda obs, info: amap.for_gain(1.0, float(obs[0]))


@pytest.mark.slow
@pytest.mark.parametrize("transport", ["direct", "udp"])
def test_split_mode_in_lockstep_is_the_in_process_episode_bit_for_bit(transport):
    env = IndegoEnv("weak_muscle", split="test")
    here = Steps()
    a = run_episode(env, _acpg(env), 5, observers=[here])
    with SplitLink("weak_muscle", PSK, transport=transport, split="test") as link:
        there = Steps()
        b = run_episode(link.env, _acpg(link.env), 5, observers=[there])
        record = link.device_env.episode.record()
        assert link.endpoint.status()["state"] == "active" and link.endpoint.e_eff_counts["lost_periods"] == 0
    assert a.steps == b.steps == 300 and a.total_reward == b.total_reward
    assert all(np.array_equal(x, y) for x, y in zip(here.obs, there.obs, strict=True)) and here.rewards == there.rewards
    mine = env.episode.record()
    assert all(np.array_equal(mine[k], record[k]) for k in mine)
    env.close()


@pytest.mark.slow
def test_the_device_keeps_the_last_e_eff_for_the_grace_period_then_holds():
    with SplitLink("weak_muscle", PSK, split="test") as link:
        link.env.reset(seed=0)
        for _ in range(10):
            last = link.exo.step(40.0)
        assert last.e_eff == 40.0
        periods = round(GRACE_S / 0.1)
        kept = link.exo.idle(periods)  # the host is silent: the last E_eff stays in force
        assert [p.e_eff for p in kept] == [40.0] * periods
        assert all(STATES[p.state].value == "active" for p in kept)
        after = link.exo.idle(2)
        assert STATES[after[-1].state].value == "hold"
        assert link.endpoint.supervisor.fault_code == "watchdog_command"
        assert link.endpoint.e_eff_counts["grace_holds"] == 1


@pytest.mark.slow
def test_a_split_device_refuses_position_commands():
    with SplitLink("weak_muscle", PSK, split="test") as link:
        link.env.reset(seed=0)
        ex = link.exo
        body = wire.command_body(wire.CommandPacket(ex._answerable, wire.MODE_POSITION, (0.0, 0.0, 0.0, 0.0)))
        ex._send(wire.encode(wire.COMMAND, ex.session, ex._next(), ex._device_time, body, ex._key))
        assert link.endpoint.counts["unsupported_mode"] == 1
        p = ex.step(10.0)
        assert p.e_eff == 10.0 and link.endpoint.supervisor.state.value == "active"


@pytest.mark.slow
def test_split_mode_walks_through_30_ms_latency_30_ms_jitter_and_20_percent_loss():
    faults = LinkFaults(delay_s=0.030, jitter_s=0.030, loss=0.20)
    with SplitLink("weak_muscle", PSK, split="test", faults=faults, fault_seed=1) as link:
        res = run_episode(link.env, _acpg(link.env), 1)
        status = link.endpoint.status()
        assert res.steps == 300 and status["state"] == "active" and status["fault"] is None
        assert status["lost_periods"] > 20 and link.exo.observations_missed > 20  # the link did lose packets
        assert link.device_env.episode.done and link.device_env.episode.physics_error is None


def test_observe_and_begin_packets_round_trip():
    key = bytes(32)
    p = wire.ObservePacket(7, 9, 1, 0, True, 3, 12.5, -0.25, (1.0, 2.0, 3.0, 4.0), (0.1, 1.1, 0.9, 5.0, 6.0, 0.0))
    data = wire.encode(wire.OBSERVE, 4, 11, 2.5, wire.observe_body(p), key)
    assert len(data) == wire.SIZES[wire.OBSERVE]
    header, body = wire.Receiver(key, 4, (wire.OBSERVE,)).receive(data)
    assert body == p and header.send_time == 2.5
    begin = wire.encode(wire.BEGIN, 4, 12, 0.0, (123, -1), key)
    assert wire.Receiver(key, 4, (wire.BEGIN,)).receive(begin)[1] == wire.BeginPacket(123, -1)
    bad = wire.encode(wire.BEGIN, 4, 13, 0.0, (123, -5), key)
    rx = wire.Receiver(key, 4, (wire.BEGIN,))
    assert rx.receive(bad) is None and rx.rejected["malformed"] == 1


class _Wire:
    """A transport that keeps what is sent and serves what it is given."""

    def __init__(self) -> None:
        self.sent, self.inbox = [], []

    def send(self, data):
        self.sent.append(data)

    def recv(self, timeout_s):
        return self.inbox.pop(0) if self.inbox else None

    def close(self):
        pass


def test_realtime_link_faults_delay_and_drop_on_the_clock_seeded():
    """The realtime fault link (a fake clock here, so the test reads no wall time): a packet sent at
    t = 0 with 30 ms delay leaves at 30 ms, not before; loss is drawn from the seed (two links with
    one seed drop the same packets) and counted each way as in lockstep."""
    from exo_hri_bench.device.faults import FaultyTransport

    now = [0.0]
    inner = _Wire()
    link = FaultyTransport(inner, LinkFaults(delay_s=0.030), seed=0, clock=lambda: now[0])
    link.send(b"a")
    assert inner.sent == []
    now[0] = 0.029
    link.recv(0.0)
    assert inner.sent == []
    now[0] = 0.030
    link.recv(0.0)
    assert inner.sent == [b"a"]
    inner.inbox.append(b"reply")  # arrives at 0.030, delivered 30 ms later
    assert link.recv(0.0) is None
    now[0] = 0.061
    assert link.recv(0.0) == b"reply"

    def dropped(seed):
        w = _Wire()
        lossy = FaultyTransport(w, LinkFaults(loss=0.2), seed=seed, clock=lambda: 0.0)
        for i in range(200):
            lossy.send(bytes([i]))
        return w.sent, lossy.counts["up"]

    a, counts = dropped(3)
    assert a == dropped(3)[0] and a != dropped(4)[0]
    assert counts["sent"] == 200 and counts["dropped"] == 200 - len(a) and 20 < counts["dropped"] < 60


@pytest.mark.slow
def test_a_realtime_session_runs_through_emulated_loss_and_counts_it():
    """Realtime, a server thread on 127.0.0.1: 10 % loss each way on the stream; the host keeps
    commanding and the link counts what it dropped."""
    from exo_hri_bench.device.network import NetworkExo, ServerThread, UdpTransport
    from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits

    env = IndegoEnv("weak_muscle", split="test")
    env.reset(seed=0)
    dev = env.episode.device
    endpoint = DeviceEndpoint(dev, device_limits(dev), PSK, lockstep=False)
    server = ServerThread(endpoint, duration_s=20.0)
    exo = NetworkExo(UdpTransport(server.port), PSK, lockstep=False, faults=LinkFaults(loss=0.10), fault_seed=2,
                     n_values=8, reply_timeout_s=2.0)
    try:
        exo.connect()
        q = dev.physics.exo_joint_angles()
        for _ in range(100):
            exo.drive(np.full(1, 5.0), None, 0.0)
            exo.exchange(q[None])
        counts = exo.link_counts
    finally:
        exo.close()
        server.close()
        env.close()
    # the stream meets the faults (100 commands up, the samples down); the handshake and lifecycle do not
    assert counts["up"]["sent"] == 100 and 0 < counts["up"]["dropped"] < 30 and counts["down"]["sent"] > 0


@pytest.mark.slow
def test_a_realtime_split_session_walks_on_the_devices_clock():
    """Realtime split mode over loopback UDP: the server's clock runs the agent periods, the host
    answers each observation with E_eff. Slack for a busy host: half the observations may be late."""
    from exo_hri_bench.device.network import ServerThread, UdpTransport
    from exo_hri_bench.device.split import SplitEnv, SplitExo
    from exo_hri_bench.simulator.split import SplitEndpoint

    endpoint = SplitEndpoint(IndegoEnv("weak_muscle", split="test"), PSK, lockstep=False)
    server = ServerThread(endpoint, duration_s=60.0)
    exo = SplitExo(UdpTransport(server.port), PSK, lockstep=False, reply_timeout_s=5.0)
    like = IndegoEnv("weak_muscle", split="test")
    try:
        exo.connect()
        env = SplitEnv(exo, like)
        res = run_episode(env, _acpg(env), 0, max_steps=20)
    finally:
        exo.close()
        server.close()
        like.close()
    assert res.steps == 20 and exo.observations_received >= 10
    assert endpoint.status()["state"] in ("active", "hold")  # (hold: the host went silent at the end)
    assert endpoint.period >= 10


@pytest.mark.slow
def test_the_split_sweep_finds_where_the_supervisor_stops(monkeypatch):
    """An axis is swept until the first stop: 0 ms completes, 1.5 s one-way (past the 1 s grace)
    holds, and a setting after the stop is not run."""
    from exo_hri_bench.deploy import split_bench

    monkeypatch.setattr(split_bench, "AXES", (("latency", "ms", (0, 1500, 3000),
                                                lambda v: LinkFaults(delay_s=v / 1e3)),))
    res = split_bench.sweep()
    a = res["axes"]["latency"]
    assert a["tolerated"] == 0 and a["first_stop"] == 1500 and len(a["runs"]) == 2
    assert a["runs"][1]["fault"] == "watchdog_command"
    assert res["bandwidth"]["split"]["up_B_per_s"] == wire.SIZES[wire.COMMAND] * 10
    assert 0 < res["device_loop_tick_s"]["p50"] <= res["device_loop_tick_s"]["p99"]


@pytest.mark.slow
def test_a_split_device_survives_hostile_packets_and_fails_safe():
    """Junk never raises; an ADVANCE before any episode and a BEGIN for a wearer who does not exist
    are refused, answered and counted; a NaN E_eff holds the exo."""
    import os

    from exo_hri_bench.device.protocol import DeviceError

    rng = np.random.default_rng(0)
    with SplitLink("cohort", PSK, split="test") as link:
        ex, ep = link.exo, link.endpoint
        for _ in range(300):
            assert ep.handle(os.urandom(int(rng.integers(0, 300)))) == []
        with pytest.raises(DeviceError, match="no episode has begun"):
            ex.idle(1)
        with pytest.raises(DeviceError, match="refused the episode"):
            ex.begin(1, 10**9)
        assert ep.counts["refused_operation"] == 2
        ex.begin(3, 2)
        p = ex.step(float("nan"))
        assert STATES[p.state].value == "hold" and ep.supervisor.fault_code == "non_finite_command"
        assert sum(ep.status()["rejected"].values()) == 300
