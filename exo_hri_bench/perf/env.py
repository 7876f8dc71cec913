"""``bench env``: the cost of a physics task against the raw physics of the same model.

``realtime_factor`` is simulated seconds per wall second of ``env.step`` with everything a step does
(user model and redundancy solve, iCPG, PD servos, sensors, estimator, reward, observations), the
ACPG acting (E_eff = E). ``ratio_to_raw_physics`` divides that cost by the wall time of the
episode's own ``mj_step`` calls (each timed where it is made — in C, by the compiled plant loop —
so the same model, states and simulated time), per episode, the median over the episodes printed.

``mj_step_us_held_controls`` is plain ``mj_step``
from the final state with the controls held, for comparison (legs settling under held commands step
faster than walking). Both are medians over repeats, on one core (the process is pinned where the
OS allows). Resets (a 2 s warm-up walk, and for cohorts a recompile) are reported on their own, not in
the ratio.

The machine's speed changes from hour to hour on a shared host, so every run also times dm_control's
walker as a yardstick, before and after the episodes: ``walker_mj_step_us`` is the mean of the two
medians and ``cost_in_walker_steps`` the env's wall time per physics step in walker steps, which
moves less with the machine than ``realtime_factor`` does.
"""

from __future__ import annotations

import os
import time

import mujoco
import numpy as np


def _pin_one_core() -> int | None:
    try:
        cpu = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {cpu})
        return cpu
    except (AttributeError, OSError):
        return None


class _Clock:
    """An observer that notes when an episode's reset ended and its last step did, and starts timing
    ``mj_step`` (inside the compiled loop) at the reset's end."""

    def __init__(self, env) -> None:
        self.env, self.started, self.ended = env, 0.0, 0.0

    def on_reset(self, obs, info) -> None:
        self.env.episode.time_physics(True)
        self.started = time.perf_counter()

    def on_episode(self, info) -> None:
        self.ended = time.perf_counter()


def bench_env(task: str = "weak_muscle", episodes: int = 3, seed: int = 0, steps: int | None = None) -> dict:
    """Time ``episodes`` ACPG episodes of ``task`` (``steps`` agent steps each, default the whole
    episode) and the raw physics of the same model."""
    from baselines.acpg import ACPGAgent
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.perf.model_info import walker_step_us

    cpu = _pin_one_core()
    env = IndegoEnv(task, split="test")
    agent = ACPGAgent(env)
    walker_before = walker_step_us()
    n_steps = steps or env.max_episode_steps
    env_s, phys_s, replay_s, reset_s, sim_s = [], [], [], [], 0.0
    clock = _Clock(env)
    for ep in range(episodes):
        t0 = time.perf_counter()
        run_episode(env, agent.act, seed + ep, observers=[clock], max_steps=n_steps)
        reset_s.append(clock.started - t0)
        env_s.append(clock.ended - clock.started)
        phys_s.append(env.episode.physics_wall_s)
        env.episode.time_physics(False)
        sim_s = env.episode.time_s
        # and plain mj_step on a copy of the final state, controls held (no Python between steps)
        m, d = env.physics.model.ptr, env.physics.data.ptr
        scratch = mujoco.MjData(m)
        mujoco.mj_copyData(scratch, m, d)
        t0 = time.perf_counter()
        for _ in range(round(sim_s / m.opt.timestep)):
            mujoco.mj_step(m, scratch)
        replay_s.append(time.perf_counter() - t0)
    walker = 0.5 * (walker_before + walker_step_us())
    env_med, phys_med = float(np.median(env_s)), float(np.median(phys_s))
    n_phys = max(1, round(sim_s / env.physics.model.opt.timestep))
    return {
        "task": task,
        "episodes": episodes,
        "simulated_s_per_episode": sim_s,
        "realtime_factor": sim_s / env_med,
        # the same mj_step calls the episode made, timed inside it: same model, states and time; the
        # median of the episodes' own ratios (paired: the machine's phase moves both alike)
        "ratio_to_raw_physics": float(np.median(np.divide(env_s, phys_s))),
        "ratio_per_episode": [float(e / p) for e, p in zip(env_s, phys_s, strict=True)],
        "raw_physics_realtime_factor": sim_s / phys_med,
        "mj_step_us": 1e6 * phys_med / n_phys,
        "mj_step_us_held_controls": 1e6 * float(np.median(replay_s)) / n_phys,
        "env_step_ms": 1e3 * env_med / max(1, round(sim_s / 0.1)),
        "reset_s": float(np.median(reset_s)),
        "walker_mj_step_us": walker,
        "cost_in_walker_steps": 1e6 * env_med / n_phys / walker,
        "pinned_cpu": cpu,
    }


class _Parts:
    """An observer summing each period's parts (the controller's plan, the device's exchange, the
    estimator) and timing the agent steps."""

    def __init__(self) -> None:
        self.plan = self.exchange = self.estimate = 0.0
        self.steps, self.started, self.ended = 0, 0.0, 0.0

    def on_reset(self, obs, info) -> None:
        self.started = time.perf_counter()

    def on_period(self, episode, period) -> None:
        self.plan += period.plan_s
        self.exchange += period.exchange_s
        self.estimate += period.estimate_s

    def on_step(self, obs, reward, info) -> None:
        self.steps += 1

    def on_episode(self, info) -> None:
        self.ended = time.perf_counter()


def period_breakdown(task: str = "weak_muscle", seed: int = 0) -> dict:
    """Where an agent period goes: one ACPG episode of ``task``, µs per agent period averaged over its
    300 or more periods. ``mj_step`` is timed where it is made (inside the compiled plant);
    ``plant_besides_mj_step`` is the rest of the device's exchange (the user, the samples, the sensor
    noise); ``icpg_plan`` the controller's rollout and joint commands; ``estimator`` its estimate from
    the samples; ``rest`` everything else of the step (scoring the period, the paper's state, the
    reward, the observation, the env adapter and the ACPG's own act)."""
    from baselines.acpg import ACPGAgent
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.envs.indego import IndegoEnv

    cpu = _pin_one_core()
    env = IndegoEnv(task, split="test")
    agent = ACPGAgent(env)
    parts = _Parts()

    class PhysicsClock:  # mj_step's wall time from the reset's end
        def on_reset(self, obs, info) -> None:
            env.episode.time_physics(True)

    run_episode(env, agent.act, seed, observers=[PhysicsClock(), parts])
    n, total = parts.steps, parts.ended - parts.started
    mj = 1e6 * env.episode.physics_wall_s / n
    env.episode.time_physics(False)
    us = {"mj_step": mj, "plant_besides_mj_step": 1e6 * parts.exchange / n - mj, "icpg_plan": 1e6 * parts.plan / n,
          "estimator": 1e6 * parts.estimate / n}
    us["rest"] = 1e6 * total / n - sum(us.values())
    return {"task": task, "agent_periods": n, "us_per_period": 1e6 * total / n, "parts_us": us, "pinned_cpu": cpu}


def behaviour_without_learning(task: str, episodes: int = 10, seed: int = 0) -> dict:
    """The ACPG (E_eff = E, no learning) on the test split of ``task``: per episode, time to band,
    overshoot and band exits per segment, and the estimated vs true energy at the end."""
    from baselines.acpg import ACPGAgent
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.envs.indego import IndegoEnv

    env = IndegoEnv(task, split="test")
    agent = ACPGAgent(env)
    rows = []
    for ep in range(episodes):
        info = run_episode(env, agent.act, seed + ep).info
        m = info["episode_metrics"]
        rows.append({"seed": seed + ep, "schedule_rad_s": list(env.episode.schedule),
                     "time_to_band_s": m["time_to_band_s"], "overshoot_rad_s": m["overshoot_rad_s"],
                     "band_exits": m["band_exits"], "steady_iae": m["steady_iae"],
                     "energy_estimated_j": info["energy_estimated"], "energy_true_j": info["energy_true"]})
    n_seg = len(rows[0]["time_to_band_s"])
    return {
        "task": task, "episodes": rows,
        "reached_fraction_per_segment": [float(np.mean([r["time_to_band_s"][k] is not None for r in rows]))
                                         for k in range(n_seg)],
        "median_overshoot_rad_s_per_segment": [float(np.median([r["overshoot_rad_s"][k] for r in rows]))
                                               for k in range(n_seg)],
        "max_overshoot_rad_s": float(max(max(r["overshoot_rad_s"]) for r in rows)),
        "median_band_exits_per_segment": [float(np.median([r["band_exits"][k] for r in rows])) for k in range(n_seg)],
    }


def push_energy(task: str = "strong_muscle", duration_s: float = 10.0, seed: int = 0) -> dict:
    """What one of a task's user's pushes delivers to the exo: the gait is held at Ω (E_eff = 0) while
    the user wants a much faster gait (assists every pulse) or a much slower one (resists every
    pulse). Per direction and sensor model: pulses, true and estimated interaction energy at the end,
    and the muscles' absolute work."""
    from exo_hri_bench.control.episode import Episode, LoopConfig
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.model.physics import make_physics
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.specs.taskspec import load_task

    spec = load_task(task)
    profile = spec.first_user
    physics = make_physics(SceneConfig(user=profile.body))
    rows = {}
    for sensors in ("realistic", "noise_free"):
        loop = Episode(physics, profile, LoopConfig(sensors=sensors), spec.reward_config())
        omega = loop.config.icpg.omega_ss
        for label, wanted in (("assist", omega + 1.5), ("resist", omega - 1.0)):
            run_episode(loop, lambda obs, info: 0.0, seed, {"schedule": (wanted,), "segment_s": duration_s})
            r = loop.record()
            active = (r["user_pushing"] != 0).astype(int)
            pulses = int(active[0] + np.sum(np.diff(active) == 1))
            rows[f"{sensors}/{label}"] = {
                "pulses": pulses, "energy_true_j": float(r["energy_true"][-1]),
                "energy_true_per_pulse_j": float(r["energy_true"][-1]) / max(pulses, 1),
                "energy_estimated_j": float(r["energy"][-1]),
                "muscle_abs_work_j": float(np.sum(np.abs(r["human_power"])) * loop.dt),
            }
    return {"task": task, "duration_s": duration_s, "seed": seed, "omega_rad_s": omega, "runs": rows}
