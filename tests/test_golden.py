"""Golden short episodes of every task: the same seed and actions give the same observations, rewards
and hidden state, bit for bit, across refactors (issue 18's migration check). A change of behaviour
that is meant must say so: regenerate with ``EXO_HRI_BENCH_UPDATE_GOLDEN=1 pytest tests/test_golden.py``
and bump the task's version (CHANGELOG)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import gymnasium as gym
import pytest

from exo_hri_bench.envs.registration import ENV_IDS

GOLDEN = Path(__file__).parent / "golden" / "episodes.json"
STEPS = 45  # past one gait cycle, so the one-cycle detector looks back a whole cycle
INFO_KEYS = ("omega", "omega_desired", "rho", "energy", "e_eff", "user_pushing", "energy_jump")


def _record(env_id: str) -> dict:
    env = gym.make(env_id)
    obs, info = env.reset(seed=7)
    out = {"reset": [float(x) for x in obs], "steps": []}
    for k in range(STEPS):
        obs, reward, terminated, truncated, info = env.step([0.4 * math.sin(0.9 * k)])
        out["steps"].append({"obs": [float(x) for x in obs], "reward": float(reward),
                             **{key: float(info[key]) for key in INFO_KEYS}})
    env.close()
    return out


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_golden_episode(env_id):
    got = _record(env_id)
    if os.environ.get("EXO_HRI_BENCH_UPDATE_GOLDEN") == "1":
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        data[env_id] = got
        GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    want = json.loads(GOLDEN.read_text())[env_id]
    assert got == want  # float repr round-trips exactly: bit for bit
