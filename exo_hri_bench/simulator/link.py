"""The simulated device reached through the wire, in this process: the emulator's device side
(:class:`~exo_hri_bench.simulator.endpoint.DeviceEndpoint`: supervisor and protocol) around a simulated
device, and the host's :class:`~exo_hri_bench.device.network.NetworkExo` to it, lockstep."""

from __future__ import annotations

from exo_hri_bench.device.faults import LinkFaults
from exo_hri_bench.device.network import NetworkExo, carrier
from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits


class LoopLink:
    """An :class:`~exo_hri_bench.control.episode.Episode` whose controller reaches its simulated device
    through the wire: an endpoint (supervisor + protocol) around the episode's device, a
    :class:`NetworkExo` to it over ``transport`` — ``"direct"`` (this process, no socket) or
    ``"udp"`` (a server thread on 127.0.0.1) — attached as the episode's device
    (:meth:`Episode.attach`) until :meth:`close`. Lockstep. ``bridge``: a
    :class:`~exo_hri_bench.hardware.bridged.SimulatedBridge`, through whose actuator objects the
    endpoint reaches the simulated device."""

    def __init__(self, loop, psk: bytes, *, transport: str = "direct", faults: LinkFaults | None = None,
                 fault_seed: int = 0, limits=None, bridge=None) -> None:
        self.loop = loop
        device = loop.device if bridge is None else bridge.around(loop.device)
        self.endpoint = DeviceEndpoint(device, limits or device_limits(loop.device, loop.config.icpg), psk)
        link, self._server = carrier(self.endpoint, transport)
        n_values = 12 if loop.physics.scene_config.mode == "treadmill" else 8
        self.exo = NetworkExo(link, psk, rate_hz=1.0 / loop.dt, n_values=n_values, faults=faults,
                              fault_seed=fault_seed)
        self.exo.connect()
        loop.attach(self.exo)

    def close(self) -> None:
        self.loop.attach(None)
        self.exo.close()
        if self._server is not None:
            self._server.close()

    def __enter__(self) -> LoopLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
