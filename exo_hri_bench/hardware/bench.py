"""``exo-hri-bench bench bridge``: what one 5 ms period costs through opensourceleg's objects, as a
ratio to the in-process period, all measured in one run (interleaved repeats, medians).

* **offline**: a period of :class:`~exo_hri_bench.hardware.osl_exo.OslExo` over the bridge file's
  SDK classes in the SDK's offline mode — four ``set_output_position``, four ``update()``, the
  readings and their conversions — against the in-process period of the same task (the simulated
  device's plant and sensors for one period, ``SimulatedDevice.step_sample``);
* **simulated**: the emulator's period through the bridge (:class:`~exo_hri_bench.hardware.bridged.BridgedDevice`:
  the SDK objects, then the simulated actuators, then the same plant period) against the plant
  period alone, on the same device.
"""

from __future__ import annotations

import time

import numpy as np

from exo_hri_bench.hardware.bridge_file import build_actuators, load_bridge
from exo_hri_bench.hardware.bridged import SimulatedBridge
from exo_hri_bench.hardware.osl_exo import OslExo
from exo_hri_bench.hardware.sim_actuator import posed_device


def bench_bridge(bridge_file: str = "example", task: str = "weak_muscle", periods: int = 1000,
                 repeats: int = 5) -> dict:
    """Per-period wall time (s) of each path and the ratios (see the module); ``periods`` per repeat."""
    spec = load_bridge(bridge_file)
    offline = OslExo(build_actuators(spec, offline=True), spec)
    offline.start()
    device, omega, _ = posed_device(task)
    ph = device.physics
    q, v = ph.exo_joint_angles().copy(), ph.exo_joint_velocities().copy()
    bridged = SimulatedBridge(spec).around(device)
    target = np.asarray(q, float)
    times = {"in_process": [], "offline": [], "bridged": []}
    clock, world = time.perf_counter, np.full(device.plant.n_max, omega)

    def plant_periods(step) -> float:  # the world told for each agent period, as the endpoint does
        t0 = clock()
        for _ in range(periods):
            if device.periods_left == 0:
                device.drive(world, None, 0.0)
            step(target)
        return (clock() - t0) / periods

    for _ in range(repeats):
        device.begin_episode(q, v, omega, np.random.default_rng(0))
        times["in_process"].append(plant_periods(device.step_sample))
        t0 = clock()
        for _ in range(periods):
            offline.write(target)
            offline.period()
            offline.read()
        times["offline"].append((clock() - t0) / periods)
        bridged.begin_episode(q, v, omega, np.random.default_rng(0))
        times["bridged"].append(plant_periods(bridged.step_sample))
    offline.stop()
    med = {k: float(np.median(x)) for k, x in times.items()}
    return {"bridge_file": bridge_file, "task": task, "periods": periods, "repeats": repeats,
            "period_s": med, "per_repeat_s": times,
            "offline_over_in_process": med["offline"] / med["in_process"],
            "bridged_over_in_process": med["bridged"] / med["in_process"],
            "bridge_overhead_over_in_process": (med["bridged"] - med["in_process"]) / med["in_process"]}
