"""The controller–plant boundary (issue 18): the controller (iCPG + estimator) reaches a device only
through the ExoDevice protocol; the simulation harness around it adds only the simulation-only handles
the simulated device names (``drive``: the world; ``truth``: ground truth for scoring); and a
one-sample device satisfies the protocol's block call."""

from __future__ import annotations

import contextlib

import numpy as np
from oracle.plant import python_plant

from exo_hri_bench.control.controller import IcpgController
from exo_hri_bench.control.episode import Episode, LoopConfig
from exo_hri_bench.device.protocol import ExoDevice, exchange_by_sample
from exo_hri_bench.estimation.sensors import SensorConfig, SensorModel
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.simulator.device import SimulatedDevice
from exo_hri_bench.specs.taskspec import load_task
from exo_hri_bench.user.interacting import InteractingUser

PROTOCOL = {"rate_hz", "now", "read", "write", "exchange", "has_sample"}
SIMULATION_ONLY = {"drive", "truth", "begin_episode", "set_band", "time_physics", "physics_wall_s"}


class Recorder:
    """Forwards everything to a device and notes each attribute the loop asks it for."""

    def __init__(self, device) -> None:
        object.__setattr__(self, "_device", device)
        object.__setattr__(self, "used", set())

    def __getattr__(self, name):
        self.used.add(name)
        return getattr(self._device, name)

    def __setattr__(self, name, value):
        self.used.add(name)
        setattr(self._device, name, value)


def test_the_loop_uses_only_the_protocol_and_the_named_simulation_handles():
    spec = load_task("weak_muscle")
    physics = make_physics(SceneConfig(user=spec.user.body))
    for oracle in (True, False):
        with python_plant() if oracle else contextlib.nullcontext():
            loop = Episode(physics, spec.user, LoopConfig(warmup_s=0.2), RewardConfig())
        loop.device = Recorder(loop.device)
        loop.reset((2.0,), 1.0, np.random.default_rng(0))
        for _ in range(3):
            loop.run_agent_period(5.0)
        assert loop.device.used <= PROTOCOL | SIMULATION_ONLY, loop.device.used - PROTOCOL - SIMULATION_ONLY
        assert "exchange" in loop.device.used and "drive" in loop.device.used
    assert isinstance(loop.device._device, ExoDevice)  # structurally: every protocol member is there


def test_the_controller_uses_only_the_protocol():
    """The controller alone, on a device whose world the test sets: protocol members only, and the
    period's samples are the device's own."""
    spec = load_task("weak_muscle")
    physics = make_physics(SceneConfig(user=spec.user.body))
    sensors = SensorConfig.noise_free()
    noise = SensorModel(sensors, np.random.default_rng(0))
    device = SimulatedDevice(physics, InteractingUser(physics, spec.user), noise, 20)
    floating = physics.scene_config.mode == "treadmill"
    controller = IcpgController(spec.user.body, sensors, LoopConfig().icpg, floating)
    q, v = controller.reset()
    device.reset(q, v, controller.cpg.state.omega, np.random.default_rng(1))
    seen = Recorder(device)
    for _ in range(3):
        plan = controller.plan(5.0, 20)
        device.drive(plan.omega, 2.0, 1.0)  # the test plays the world, outside the recorder
        period = controller.execute(seen, plan)
        assert period.t.shape == (20,) and period.tau_est.shape == (20, 4)
        np.testing.assert_array_equal(period.values, device.read_block()[1])
    assert seen.used == {"exchange"}, seen.used


def _device(spec, physics):
    sensors = SensorModel(SensorConfig.noise_free(), np.random.default_rng(0))
    dev = SimulatedDevice(physics, InteractingUser(physics, spec.user), sensors, 20)
    q = np.array([0.3, -0.2, 0.4, 0.1])
    dev.reset(q, np.zeros(4), 1.8, np.random.default_rng(1))
    return dev, q


def test_a_one_sample_device_gives_the_block_calls_samples():
    """exchange_by_sample (write, wait, read — what hardware does) equals the simulated block call."""
    spec = load_task("weak_muscle")
    block_dev, q = _device(spec, make_physics(SceneConfig(user=spec.user.body)))
    single_dev, _ = _device(spec, make_physics(SceneConfig(user=spec.user.body)))
    targets = q + 0.05 * np.sin(np.arange(20)[:, None] * 0.3 + np.arange(4))
    omega = np.full(20, 1.8)
    block_dev.drive(omega, 2.0, 1.0)
    t_block, v_block = block_dev.exchange(targets)

    class OneSample:  # the simulated device seen one period at a time, as a networked one is
        rate_hz, now, read = single_dev.rate_hz, single_dev.now, single_dev.read

        def write(self, row):
            single_dev.drive(omega[:1], 2.0, 1.0)
            single_dev.write(row)

    t_one, v_one = exchange_by_sample(OneSample(), targets, wait=lambda: None)
    np.testing.assert_allclose(t_one, t_block, rtol=0, atol=1e-12)  # a clock summed per period vs t0 + k·dt
    np.testing.assert_array_equal(v_one, v_block)
