"""Model facts and the raw-physics benchmark behind ``exo-hri-bench model info`` / ``bench physics``."""

from __future__ import annotations

import statistics
import time
from typing import Any

import mujoco
import numpy as np

from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.model.strength import max_isometric_torques


def model_info(cfg: SceneConfig | None = None) -> dict[str, Any]:
    cfg = cfg or SceneConfig()
    physics = make_physics(cfg)
    m = physics.model.ptr
    body_mass = {m.body(i).name: float(m.body_mass[i]) for i in range(m.nbody)}
    exo_mass = sum(v for k, v in body_mass.items() if k.startswith("indego/"))
    human_mass = sum(v for k, v in body_mass.items() if k.startswith("human/"))
    return {
        "mode": cfg.mode,
        "user": {"height_m": cfg.user.height_m, "mass_kg": cfg.user.mass_kg, "sex": cfg.user.sex,
                 "strength": cfg.user.strength},
        "timestep_s": float(m.opt.timestep),
        "nq": int(m.nq),
        "nv": int(m.nv),
        "nu": int(m.nu),
        "na": int(m.na),
        "n_muscles": len(physics.muscle_names),
        "muscles": list(physics.muscle_names),
        "cuffs": list(physics.cuff_names),
        "exo_mass_kg": exo_mass,
        "human_mass_kg": human_mass,
        "max_isometric_torque_nm": max_isometric_torques(physics),
        "exo_torque_limit_nm": float(physics.motor_torque_limits.max()),
    }


def bench_physics(cfg: SceneConfig | None = None, steps: int = 2000, repeats: int = 7, seed: int = 0) -> dict:
    """Median µs per raw ``mj_step`` (batched in C with ``nstep``) under random muscle and motor
    commands, and the real-time factor (simulated s per wall s). One thread."""
    cfg = cfg or SceneConfig()
    physics = make_physics(cfg)
    m, d = physics.model.ptr, physics.data.ptr
    rng = np.random.default_rng(seed)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    mujoco.mj_forward(m, d)
    times = []
    for _ in range(repeats):
        d.ctrl[:] = rng.uniform(lo, hi)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        times.append((time.perf_counter() - t0) / steps)
    us = statistics.median(times) * 1e6
    walker = walker_step_us(steps, repeats)
    walking = walking_step_us(cfg) if cfg.mode == "treadmill" else None
    return {
        "mode": cfg.mode,
        "timestep_s": float(m.opt.timestep),
        "mj_step_us": us,
        "mj_step_us_all": [t * 1e6 for t in times],
        "realtime_factor": float(m.opt.timestep) / (us * 1e-6),
        "steps_per_repeat": steps,
        "finite": bool(np.all(np.isfinite(d.qpos))),
        # walking: the exo's PD on the nominal gait, feet on the belt (contacts), a target per step
        "walking_mj_step_us": walking and walking["us"],
        "walking_realtime_factor": walking and float(m.opt.timestep) / (walking["us"] * 1e-6),
        "walking_contacts_mean": walking and walking["contacts"],
        # dm_control's walker on the same machine, for scale against published figures
        "walker_mj_step_us": walker,
        "ratio_to_walker": us / walker,
    }


def walking_step_us(cfg: SceneConfig, duration_s: float = 12.0, settle_s: float = 2.0) -> dict:
    """Median µs per ``mj_step`` while the exo's PD servos walk the relaxed user through the nominal
    iCPG gait on the treadmill, one step per call with the targets written between calls (as a
    controller does); the first ``settle_s`` are not timed. Also the mean number of contacts."""
    from exo_hri_bench.perf.nominal_gait import NominalGait

    physics = make_physics(cfg)
    m, d = physics.model.ptr, physics.data.ptr
    gait = NominalGait(physics)
    clock, step = time.perf_counter, mujoco.mj_step
    times, contacts = [], []
    settle = round(settle_s / m.opt.timestep)
    for k in range(round(duration_s / m.opt.timestep)):
        physics.set_exo_targets(gait.next_targets())
        t0 = clock()
        step(m, d)
        if k >= settle:
            times.append(clock() - t0)
            contacts.append(d.ncon)
    return {"us": statistics.median(times) * 1e6, "contacts": float(np.mean(contacts))}


def walker_step_us(steps: int = 2000, repeats: int = 7) -> float:
    """Median µs per raw ``mj_step`` of dm_control's ``walker`` (a common speed yardstick)."""
    from dm_control import suite

    physics = suite.load("walker", "walk", task_kwargs={"random": 0}).physics
    m, d = physics.model.ptr, physics.data.ptr
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        times.append((time.perf_counter() - t0) / steps)
    return statistics.median(times) * 1e6
