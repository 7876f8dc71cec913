"""Split mode, the host side: a policy on the host, the 200 Hz loop on the device. The host sends one
E_eff per agent period (a COMMAND of mode split) and gets the agent's observation back (OBSERVE);
the device side is :mod:`exo_hri_bench.simulator.split` (emulated) or a real device speaking the same
packets.

:class:`SplitExo` is the host's end of the link (handshake, lifecycle and faults as
:class:`~exo_hri_bench.device.network.NetworkExo`); :class:`SplitEnv` is a Gymnasium env over it
with the task's spaces and action map, so any agent runs unchanged: in lockstep and with nothing
lost its episodes equal the in-process env's, bit for bit. A lost OBSERVE leaves the host with the
last observation it had (``info["observation_age_periods"]`` counts how old) and a reward of 0; the
episode's end is the device's.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from exo_hri_bench.device import wire
from exo_hri_bench.device.network import NetworkExo
from exo_hri_bench.device.protocol import DeviceError
from exo_hri_bench.device.supervisor import STATES, fault_name


class SplitExo(NetworkExo):
    """The host's end of a split-mode link: :meth:`begin` an episode, :meth:`step` one agent period."""

    RECEIVES = (wire.OBSERVE, wire.STATUS)

    def __init__(self, transport, psk: bytes, *, lockstep: bool = True, faults=None, fault_seed: int = 0,
                 reply_timeout_s: float = 1.0, observe_timeout_s: float = 0.2) -> None:
        super().__init__(transport, psk, rate_hz=10.0, n_values=8, lockstep=lockstep, faults=faults,
                         fault_seed=fault_seed, reply_timeout_s=reply_timeout_s)
        self.observe_timeout_s = float(observe_timeout_s)
        self.newest: wire.ObservePacket | None = None
        #: The device's end of the last agent period as the lockstep clock reported it (seen before the
        #: link may lose the packet, as the device time is).
        self.period_done = False
        self.observations_received = self.observations_missed = 0

    def begin(self, seed: int, user_index: int | None = None) -> wire.ObservePacket:
        """A new episode on the device from ``seed`` (the task's own user when ``user_index`` is None):
        its first observation. Arms the device (stop, configure, activate)."""
        self.stop()
        self.configure()
        self.activate()
        self.newest, self.period_done = None, False
        self._send_session(wire.BEGIN, (int(seed), -1 if user_index is None else int(user_index)))
        deadline = time.monotonic() + self.reply_timeout_s
        while time.monotonic() < deadline:
            data = self.transport.recv(deadline - time.monotonic())
            kind = None if data is None else self._accept(data, [])
            if kind == wire.OBSERVE:
                return self.newest
            if kind == wire.STATUS and self._refused:
                raise DeviceError(f"the device refused the episode (seed {seed}, user {user_index})")
        raise DeviceError("the device did not begin the episode (no OBSERVE)")

    def step(self, e_eff: float) -> wire.ObservePacket | None:
        """Send E_eff for the next agent period and let it run (lockstep: ADVANCE); the OBSERVE that
        arrived during it, or ``None`` if it was lost or late."""
        body = wire.command_body(wire.CommandPacket(self._answerable, wire.MODE_SPLIT, (float(e_eff), 0.0, 0.0, 0.0)))
        command = wire.encode(wire.COMMAND, self.session, self._next(), self._device_time, body, self._key)
        got: list = []
        if self.lockstep:
            self._lockstep_period(command, got)
        else:  # realtime: the device's clock runs the period; wait for its OBSERVE
            self._send(command)
            deadline = time.monotonic() + self.observe_timeout_s
            while (left := deadline - time.monotonic()) > 0:
                data = self.transport.recv(left)
                if data is None or self._accept(data, got) == wire.OBSERVE:
                    break
            self._check_samples_flow()
        if got:
            self.observations_received += 1
        else:
            self.observations_missed += 1
        return got[-1] if got else None

    def idle(self, periods: int) -> list[wire.ObservePacket]:
        """Lockstep only: let ``periods`` agent periods pass without sending E_eff (a host that
        stopped); the observations that arrived."""
        if not self.lockstep:
            raise RuntimeError("idle() is for lockstep devices (a realtime device runs on its own clock)")
        got: list = []
        for _ in range(int(periods)):
            self._lockstep_period(None, got)
        return got

    def _answer_to_advance(self, kind: int | None) -> bool:
        if kind == wire.STATUS and self._refused:
            raise DeviceError("the device refused ADVANCE: no episode has begun, or it runs in realtime (connect "
                              "with --realtime)")
        return kind == wire.OBSERVE

    def _peek_time(self, data: bytes):
        got = wire.Receiver(self._key, self.session, self.RECEIVES).receive(data)
        if got is None:
            return None
        self._device_time = got[0].send_time
        if got[0].kind == wire.OBSERVE:
            self.period_done = got[1].done
            return wire.SENSOR  # (the lockstep period's answer, for NetworkExo's loop)
        return got[0].kind

    def _keep(self, header: wire.Header, p, got: list) -> None:
        if header.kind == wire.OBSERVE:
            if self.newest is None or p.period >= self.newest.period:
                self.newest = p
                got.append(p)
            if self._down is None:
                self.period_done = p.done
            self._last_sample_wall = time.monotonic()


class SplitEnv(gym.Env):
    """A Gymnasium env whose episodes run on a split-mode device through ``exo`` (:class:`SplitExo`),
    with ``env``'s spaces and action map (an :class:`~exo_hri_bench.envs.indego.IndegoEnv` of the task,
    paper observation; it is not stepped)."""

    def __init__(self, exo: SplitExo, like) -> None:
        self.exo, self.action_map = exo, like.action_map
        self.observation_space, self.action_space = like.observation_space, like.action_space
        self._low, self._high = like.observation_space.low, like.observation_space.high
        self._last: wire.ObservePacket | None = None
        self._age = 0

    def _obs(self, p: wire.ObservePacket) -> np.ndarray:
        obs = np.array(p.observation, dtype=np.float32)
        np.maximum(obs, self._low, out=obs)
        return np.minimum(obs, self._high, out=obs)

    def _info(self, p: wire.ObservePacket) -> dict:
        return {**dict(zip(wire.OBSERVE_INFO, p.info, strict=True)), "device_state": STATES[p.state].value
                if p.state < len(STATES) else "fault", "device_fault": fault_name(p.fault),
                "observation_age_periods": self._age}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        user = None if not options else options.get("user_index")
        self._last, self._age = self.exo.begin(0 if seed is None else int(seed), user), 0
        return self._obs(self._last), self._info(self._last)

    def step(self, action):
        from exo_hri_bench.validation import checked_action

        a = float(checked_action(action, "SplitEnv.step")[0])
        e_eff = self.action_map.effective_energy(min(max(a, -1.0), 1.0), self._last.observation[0])
        p = self.exo.step(e_eff)
        if p is None:
            self._age += 1
            return self._obs(self._last), 0.0, False, self.exo.period_done, self._info(self._last)
        self._last, self._age = p, 0
        return self._obs(p), float(p.reward), False, bool(p.done or self.exo.period_done), self._info(p)
