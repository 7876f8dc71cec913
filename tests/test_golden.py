"""Golden short episodes of every task: the same seed and actions give the same observations, rewards
and hidden state, bit for bit, across refactors (issue 18's migration check). A change of behaviour
that is meant must say so: regenerate with ``EXO_HRI_BENCH_UPDATE_GOLDEN=1 pytest tests/test_golden.py``
and bump the task's version (CHANGELOG).

The file records the MuJoCo version and the platform it was made on (machine, numpy version and
the SIMD features numpy found on the CPU). Under both the check is bit for bit; under another
MuJoCo (a fresh install takes the newest in range) or another CPU it allows rounding-level
differences only (relative 1e-9): MuJoCo 4.2.0 moved these episodes by at most 3e-13 from 4.1.0's,
and an AMD EPYC host (no AVX-512) reproduced the episodes recorded on an earlier machine only to
3e-13 under the same versions (SIMD kernels that round differently on another CPU are the likely
cause; the earlier machine's CPU was not recorded);
a change of physics would move them by far more."""

from __future__ import annotations

import json
import math
import os
import platform
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from exo_hri_bench.envs.registration import ENV_IDS

GOLDEN = Path(__file__).parent / "golden" / "episodes.json"
STEPS = 45  # past one gait cycle, so the one-cycle detector looks back a whole cycle
INFO_KEYS = ("omega", "omega_desired", "rho", "energy", "e_eff", "user_pushing", "energy_jump")
VERSION_KEY = "_mujoco_version"
PLATFORM_KEY = "_platform"
#: Relative tolerance across MuJoCo versions (rounding, not physics).
ACROSS_VERSIONS_RTOL = 1e-9


def _platform() -> str:
    """What besides MuJoCo's version decides the last bits: machine, numpy, the CPU's SIMD features."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    return f"{platform.machine()} numpy {np.__version__} " + ",".join(sorted(k for k, on in features.items() if on))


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


def _numbers(episode: dict) -> np.ndarray:
    return np.array(episode["reset"] + [x for step in episode["steps"] for key in sorted(step)
                                        for x in (step[key] if isinstance(step[key], list) else [step[key]])])


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_golden_episode(env_id):
    got = _record(env_id)
    if os.environ.get("EXO_HRI_BENCH_UPDATE_GOLDEN") == "1":
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        if data.get(VERSION_KEY) != mujoco.__version__ or data.get(PLATFORM_KEY) != _platform():
            data = {}  # one MuJoCo and platform for the whole file: regenerate every episode
        data[env_id], data[VERSION_KEY], data[PLATFORM_KEY] = got, mujoco.__version__, _platform()
        GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    data = json.loads(GOLDEN.read_text())
    want = data[env_id]
    if data[VERSION_KEY] == mujoco.__version__ and data.get(PLATFORM_KEY) == _platform():
        assert got == want  # float repr round-trips exactly: bit for bit
    else:
        np.testing.assert_allclose(_numbers(got), _numbers(want), rtol=ACROSS_VERSIONS_RTOL, atol=1e-12)


def test_the_golden_comparison_catches_a_small_change():
    """Across versions the check still fails on a change far below any physics effect (1e-6)."""
    want = json.loads(GOLDEN.read_text())["ExoHRI/Indego-WeakMuscle-v4"]
    nudged = json.loads(json.dumps(want))
    nudged["steps"][10]["energy"] *= 1 + 1e-6
    with pytest.raises(AssertionError):
        np.testing.assert_allclose(_numbers(nudged), _numbers(want), rtol=ACROSS_VERSIONS_RTOL, atol=1e-12)
