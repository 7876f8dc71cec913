"""One episode of a physics task with an agent, written out: time series, metrics, plots, video."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench import provenance
from exo_hri_bench.control.episode import RECORD_CHANNELS
from exo_hri_bench.io import atomic_write, jsonable
from exo_hri_bench.plots import plot_rollout

log = logging.getLogger(__name__)


def write_timeseries(path: Path, record: dict[str, np.ndarray]) -> None:
    """CSV of the sensor-rate record, one column per channel element (``exo_q_0`` … ``exo_q_3``)."""
    cols, names = [], []
    for key, width in RECORD_CHANNELS.items():
        arr = np.asarray(record[key], float).reshape(len(record["t"]), -1)
        cols.append(arr)
        names += [key] if width == 1 else [f"{key}_{i}" for i in range(width)]
    data = np.hstack(cols)
    tmp = path.with_name(f".{path.name}.tmp")
    np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    os.replace(tmp, path)


def rollout(task: str, agent: str, out_dir: str | Path, seed: int = 0, split: str = "test",
            user_index: int | None = None, budget_steps: int = 0, action_mode: str = "energy",
            video: bool = True, fps: int = 5, save_agent: str | Path | None = None) -> dict[str, Any]:
    """Train ``agent`` (``budget_steps`` on the training split), run one ``split`` episode and write
    ``timeseries.csv``, ``metrics.json``, ``omega.png``, ``energy.png``, ``joints.png`` and ``rollout.mp4``;
    the trained agent into folder ``save_agent`` when given (``validate --agent FOLDER`` reads it)."""
    from baselines.base import act, guarded
    from baselines.registry import make_agent
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.envs.indego import IndegoEnv

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    policy = make_agent(agent)
    guarded(policy, "train", lambda: IndegoEnv(task, split="train", action_mode=action_mode), budget_steps, seed)
    if save_agent is not None:
        policy.save(save_agent)
    env = IndegoEnv(task, split=split, action_mode=action_mode, user_index=user_index,
                    render_mode="rgb_array" if video else None)
    every = max(1, round(10 / fps))
    frames: list = []

    class Frames:  # the reset's frame, then one every ``every`` agent steps
        steps = 0

        def on_reset(self, obs, info) -> None:
            frames.append(env.render())

        def on_step(self, obs, reward, info) -> None:
            self.steps += 1
            if self.steps % every == 0:
                frames.append(env.render())

    result = run_episode(env, lambda obs, info: act(policy, obs, info), seed, observers=[Frames()] if video else ())
    total, steps, info = result.total_reward, result.steps, result.info
    record = env.episode.record()
    metrics = {
        "task": task, "task_version": env.task_spec.version, "agent": agent,
        "privileged": bool(getattr(policy, "privileged", False)), "split": split, "seed": seed,
        "budget_steps": budget_steps, "action_mode": action_mode, "provenance": provenance.record([task]),
        "user": {**env.profile.to_dict(), "band_rad_s": env.episode.band},
        "schedule_rad_s": list(env.episode.schedule), "segment_s": env.episode.segment_s,
        "return": total, "steps": steps, **info["episode_metrics"],
    }
    write_timeseries(out / "timeseries.csv", record)
    atomic_write(out / "metrics.json", json.dumps(jsonable(metrics), indent=2))
    plot_rollout(record, env.episode.band, out, f"{task} · {agent} · seed {seed}")
    if video:
        import imageio.v2 as imageio

        with imageio.get_writer(out / "rollout.mp4", fps=fps, codec="libx264", macro_block_size=8) as writer:
            for frame in frames:
                writer.append_data(frame)
    env.close()
    return metrics
