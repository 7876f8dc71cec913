"""A split-mode session in this process (:mod:`exo_hri_bench.simulator.split` behind the wire,
:mod:`exo_hri_bench.device.split` in front): what ``validate`` and the tests walk split mode with."""

from __future__ import annotations

from exo_hri_bench.simulator.split import GRACE_S, SplitEndpoint


class SplitLink:
    """A split-mode session in this process: a :class:`SplitEndpoint` over a device-side env of
    ``task`` (``env_kwargs`` for :class:`~exo_hri_bench.envs.indego.IndegoEnv`), a host
    :class:`~exo_hri_bench.device.split.SplitExo` to it over ``transport`` (``"direct"`` or ``"udp"``,
    a server thread on 127.0.0.1) with seeded ``faults``, and :attr:`env`, the host's
    :class:`~exo_hri_bench.device.split.SplitEnv`; the device-side loop through ``bridge`` (a
    :class:`~exo_hri_bench.hardware.bridged.SimulatedBridge`) when given. Lockstep; :meth:`close` ends it."""

    def __init__(self, task: str, psk: bytes, *, transport: str = "direct", faults=None, fault_seed: int = 0,
                 grace_s: float = GRACE_S, bridge=None, **env_kwargs) -> None:
        from exo_hri_bench.device.network import carrier
        from exo_hri_bench.device.split import SplitEnv, SplitExo
        from exo_hri_bench.envs.indego import IndegoEnv

        self.device_env = IndegoEnv(task, **env_kwargs)
        self.endpoint = SplitEndpoint(self.device_env, psk, grace_s=grace_s, bridge=bridge)
        link, self._server = carrier(self.endpoint, transport)
        self.exo = SplitExo(link, psk, faults=faults, fault_seed=fault_seed)
        self.exo.connect()
        host_like = IndegoEnv(task, **env_kwargs)  # the spaces and the action map, never stepped
        self.env = SplitEnv(self.exo, host_like)
        host_like.close()

    def close(self) -> None:
        self.exo.close()
        if self._server is not None:
            self._server.close()
        self.device_env.close()

    def __enter__(self) -> SplitLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
