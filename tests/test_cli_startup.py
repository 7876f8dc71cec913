"""The command line starts light: parsing arguments and printing help load none of the heavy stack
(SciPy's statistics, dm_control, MuJoCo, torch, stable-baselines3); each command imports what it runs."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("scipy.stats", "dm_control", "mujoco", "torch", "stable_baselines3", "pinocchio", "matplotlib")


def test_importing_the_cli_loads_no_heavy_module():
    code = ("import sys, exo_hri_bench.cli; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "", f"importing exo_hri_bench.cli loads {loaded}"
