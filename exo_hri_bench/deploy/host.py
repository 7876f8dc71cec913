"""A host session against a standalone emulated Indego (``exo-hri-bench device connect``): the
controller over :class:`~exo_hri_bench.device.network.NetworkExo`, the ACPG (E_eff = E) or a constant
E_eff, and the emulator's world (the task's hidden schedule, the treadmill) sent as WORLD packets."""

from __future__ import annotations

import time

import numpy as np

from exo_hri_bench.control.controller import IcpgController
from exo_hri_bench.control.episode import LoopConfig, scheduled_frequency
from exo_hri_bench.icpg.agent import AGENT_DT_S
from exo_hri_bench.icpg.targets import walking_speed

#: The relaxed walk before a host session's schedule begins (s), on both sides of the link.
WARMUP_S = 2.0


def task_intent(task: str, warmup_s: float = WARMUP_S):
    """The simulated wearer's desired frequency for ``device serve``: relaxed (``None``) for
    ``warmup_s`` after an episode begins, then ``task``'s test schedule — the hidden ground truth,
    kept on the emulator's side of the link."""
    from exo_hri_bench.specs.taskspec import load_task

    spec = load_task(task)
    schedule = spec.test_schedule or (LoopConfig().icpg.omega_ss,)

    def intent(t: float) -> float | None:
        return None if t < warmup_s - 1e-9 else scheduled_frequency(schedule, spec.segment_s, t - warmup_s)

    return intent


def run_host(exo, task: str, seconds: float, seed: int = 0, e_eff: float | None = None,
             warmup_s: float = WARMUP_S, ground_truth_on_wire: bool = False) -> dict:
    """Walk ``seconds`` after a relaxed ``warmup_s`` on ``task``'s test user and schedule; E_eff = the
    estimated E (ACPG) unless ``e_eff`` (J) is given. The wearer's desired frequency is the emulator's
    own (:func:`task_intent`, which ``device serve`` gives it) unless ``ground_truth_on_wire``: then
    each WORLD carries it. Returns the gait frequency at the end of each agent period, E, the
    device's status and the wall time per period."""
    from exo_hri_bench.specs.taskspec import load_task

    spec = load_task(task)
    profile = spec.first_user
    config = LoopConfig()
    controller = IcpgController(profile.body, config.sensor_config(), config.icpg, floating=exo.n_values == 12)
    n = controller.ticks_per_agent_step
    q, v = controller.reset()
    exo.begin_episode(q, v, controller.cpg.state.omega, seed)
    exo.arm()
    schedule = spec.test_schedule or (config.icpg.omega_ss,)
    segment = spec.segment_s
    warm = round(warmup_s / AGENT_DT_S)
    e_raw = e_base = 0.0
    omega, energy, wall = [], [], []
    for k in range(warm + round(seconds / AGENT_DT_S)):
        t0 = time.perf_counter()
        walking = k >= warm
        if k == warm:
            e_base = e_raw
        e = e_raw - e_base
        s = controller.cpg.state
        belt = walking_speed(profile.body.hip_height_m, s.omega, s.rho)
        plan = controller.plan((e if e_eff is None else e_eff) if walking else 0.0, n)
        desired = scheduled_frequency(schedule, segment, (k - warm) * AGENT_DT_S) if walking else None
        exo.drive(plan.omega, desired if ground_truth_on_wire else None, belt)
        period = controller.execute(exo, plan)
        if len(period.t):
            e_raw = float(np.sum(period.energy[-1]))
        wall.append(time.perf_counter() - t0)
        if walking:
            omega.append(float(plan.omega[-1]))
            energy.append(e_raw - e_base)
    return {"omega": omega, "energy": energy, "schedule": list(schedule), "segment_s": segment,
            "status": exo.status(), "period_wall_s": wall}
