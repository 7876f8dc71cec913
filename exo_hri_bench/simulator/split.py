"""Split mode, the device side: the controller's 200 Hz loop (iCPG, PD targets, estimator) runs on the
device behind the wire, and only E_eff (10 Hz, host → device) and the agent's observation (device →
host) cross the link — the iCPG paper's set-up, where a policy's latency costs at most the age of
one E_eff instead of the gait.

:class:`SplitEndpoint` is the emulated Indego of that mode: an episode of the task (the controller,
the simulated device and wearer, :class:`~exo_hri_bench.control.episode.Episode`) whose device is
:class:`SupervisedDevice` — every 5 ms target the device-side controller makes passes the safety
supervisor before the drives, as a host's command does in position mode. Each agent period (a
CONTROL ADVANCE in lockstep; every 20 ticks of the server's clock in realtime) runs with the freshest
E_eff that has arrived. The E_eff watchdog: a host that stops sending leaves the last E_eff in force
for :data:`GRACE_S`, then the supervisor latches HOLD (``watchdog_command``). Before the first E_eff of
an episode the device walks the ACPG (E_eff = E).
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np

from exo_hri_bench.device import wire
from exo_hri_bench.device.supervisor import STATES, State, fault_byte
from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits

#: How long the device keeps the last E_eff when none arrives (s): 10 agent periods. Holding the
#: last E_eff keeps the iCPG at its present frequency, which is safe for that long; 20 % random loss
#: loses 10 in a row once in about 10⁷ periods.
GRACE_S = 1.0


class SupervisedDevice:
    """A simulated device whose every target passes the safety supervisor first (one sensor period at
    a time, as the position-mode endpoint applies a host's commands); everything else passes through.
    :meth:`arm` activates the supervisor at the present posture (an episode's start). After every
    period ``watch.on_tick(t, None, target applied, readings)`` is called when ``watch`` has one
    (the endpoint's hook, as in position mode)."""

    def __init__(self, device, supervisor, watch=None) -> None:
        object.__setattr__(self, "_device", device)
        object.__setattr__(self, "supervisor", supervisor)
        object.__setattr__(self, "_watch", watch)

    def exchange(self, joint_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dev, sup, ph = self._device, self.supervisor, self._device.physics
        ts, rows = [], []
        for row in np.asarray(joint_targets, float):
            target = sup.step(dev.now(), ph.exo_joint_angles(), ph.exo_joint_velocities(), row)
            if target is None:  # not armed: the drives keep the targets in force
                target = ph.data.ctrl[ph.indices.motors].copy()
            t, values = dev.step_sample(target)
            hook = None if self._watch is None else self._watch.on_tick
            if hook is not None:
                hook(t, None, target, values)
            ts.append(t)
            rows.append(values)
        return np.array(ts), np.array(rows)

    def arm(self) -> None:
        sup = self.supervisor
        sup.stop()
        sup.configure()
        sup.activate(self._device.physics.exo_joint_angles())

    def __getattr__(self, name):
        return getattr(self._device, name)


class SplitEndpoint(DeviceEndpoint):
    """The emulated split-mode Indego behind the wire, keyed by ``psk``: episodes of ``env`` (an
    :class:`~exo_hri_bench.envs.indego.IndegoEnv`, paper observation) with the controller on the device.

    Packets: BEGIN (a new episode from a seed, for a user) → OBSERVE of its first observation;
    COMMAND of mode split (E_eff in its first target; a position command is refused and counted as
    ``unsupported_mode``) → kept if it is the newest; CONTROL ADVANCE (lockstep) → one agent period,
    its OBSERVE; the other CONTROL operations as in position mode. ``bridge``: a
    :class:`~exo_hri_bench.hardware.bridged.SimulatedBridge` through whose actuator objects the
    device-side loop reaches the simulated device."""

    RECEIVES = (wire.COMMAND, wire.CONTROL, wire.BEGIN)

    def __init__(self, env, psk: bytes, *, lockstep: bool = True, grace_s: float = GRACE_S, nonce=None,
                 bridge=None) -> None:
        if env.observation_mode != "paper":
            raise ValueError("split mode carries the paper's observation (got observation_mode "
                             f"{env.observation_mode!r})")
        if not (isinstance(grace_s, float | int) and 0 < grace_s <= 10):
            raise ValueError(f"grace_s must lie in (0, 10] s (got {grace_s!r})")
        self.env, self.grace_s = env, float(grace_s)
        env.reset(seed=0)  # a first episode builds the device the supervisor's limits come from
        device = env.episode.device
        extra = {} if nonce is None else {"nonce": nonce}
        super().__init__(device, device_limits(device, env.loop_config.icpg), psk, lockstep=lockstep, **extra)
        env.episodes.connect(lambda episode: SupervisedDevice(
            episode.device if bridge is None else bridge.around(episode.device), self.supervisor, self))
        self._begun = False
        self._e_eff: tuple[int, float] | None = None  # (command sequence, E_eff) in force
        self._heard_t = 0.0  # device time the E_eff in force arrived
        self._ticks = 0
        self.period = 0
        self.e_eff_counts = {"received": 0, "lost_periods": 0, "grace_holds": 0}
        #: Wall seconds of the device-side loop per agent period (the controller's ticks and the
        #: simulated plant's), the last 10 000.
        self.period_s: deque[float] = deque(maxlen=10_000)

    # --------------------------------------------------------------------------------- packets
    def _session_packet(self, header: wire.Header, body) -> list[bytes]:
        if header.kind == wire.COMMAND:
            self._command(body)
            return []
        if header.kind == wire.BEGIN:
            return [self._begin(body)]
        if body.operation == wire.ADVANCE:
            if not self.lockstep or not self._begun:  # realtime, or no episode to run a period of
                self.counts["refused_operation"] += 1
                return [self._status(refused=True)]
            return [self.agent_period()]
        return self._control(body)

    def _command(self, cmd: wire.CommandPacket) -> None:
        if cmd.mode != wire.MODE_SPLIT:
            self.counts["unsupported_mode"] += 1  # this device runs the 200 Hz loop itself
            return
        e_eff = cmd.targets[0]
        if not math.isfinite(e_eff):
            self.supervisor.hold(self.device.now(), "non_finite_command")
            return
        seq = self._rx.last_sequence[wire.COMMAND]
        self._e_eff, self._heard_t = (seq, float(e_eff)), self.device.now()
        self.last_command_seen = seq
        self.e_eff_counts["received"] += 1

    def _begin(self, body: wire.BeginPacket) -> bytes:
        options = None if body.user_index < 0 else {"user_index": int(body.user_index)}
        try:
            self.env.reset(seed=int(body.seed), options=options)
        except (ValueError, RuntimeError):
            self.counts["refused_operation"] += 1
            return self._status(refused=True)
        self.device = self.env.episode.device
        self._physics = self.device.physics
        self._begun, self._e_eff, self.period, self._seen_at_last_period = True, None, 0, -1
        self._heard_t = self.device.now()
        self._session_lost = 0
        return self._observe(self.env.episode.paper_observation(), 0.0, False)

    # --------------------------------------------------------------------------------- periods
    def tick(self) -> bytes | None:
        """Realtime: the server's 200 Hz clock. Every agent period's worth of ticks, one agent period
        (the simulated plant is computed a period at a time; a real device runs it tick by tick)."""
        if self._rx is None or not self._begun:
            return None
        self._ticks += 1
        if self._ticks % self.env.episode.ticks_per_agent_step:
            return None
        return self.agent_period()

    def agent_period(self) -> bytes:
        """One agent period with the E_eff in force (the ACPG's before the first; after
        :data:`GRACE_S` without one, the supervisor holds), and its OBSERVE."""
        episode, sup = self.env.episode, self.supervisor
        now = self.device.now()
        if self._e_eff is None or self._e_eff[0] <= self._seen_at_last_period:
            self.e_eff_counts["lost_periods"] += 1
            self._session_lost += 1
        self._seen_at_last_period = -1 if self._e_eff is None else self._e_eff[0]
        if sup.state is State.ACTIVE and now - self._heard_t > self.grace_s + 1e-9:
            sup.hold(now, "watchdog_command")
            self.e_eff_counts["grace_holds"] += 1
        if episode.done:
            return self._observe(episode.paper_observation(), 0.0, True)
        e_eff = episode.energy_used if self._e_eff is None else self._e_eff[1]
        t0 = time.perf_counter()
        obs, _, _, done = episode.step(e_eff)
        self.period_s.append(time.perf_counter() - t0)
        self.period += 1
        self.counts["ticks"] += episode.ticks_per_agent_step
        if episode.physics_error is not None and sup.state is not State.FAULT:
            self.diverged = episode.physics_error
            sup.fault(self.device.now(), "physics_diverged")
        return self._observe(obs, episode.reward, done)

    _seen_at_last_period = -1

    def _observe(self, obs, reward: float, done: bool) -> bytes:
        info = self.env.episode.info()
        body = wire.ObservePacket(self.period, self.last_command_seen, STATES.index(self.supervisor.state),
                                  fault_byte(self.supervisor.fault_code), bool(done), self._session_lost,
                                  float(self.env.episode.e_eff), float(reward), tuple(float(x) for x in obs),
                                  tuple(float(info[k]) for k in wire.OBSERVE_INFO))
        self._sequence += 1
        self._remember(self._sequence, self.device.now())
        return wire.encode(wire.OBSERVE, self.session, self._sequence, self.device.now(), wire.observe_body(body),
                           self._key)

    @property
    def has_world(self) -> bool:
        """Whether an episode has begun (the server's realtime clock runs periods from then on)."""
        return self._begun

    def status(self) -> dict:
        return {**super().status(), **self.e_eff_counts, "period": self.period}

