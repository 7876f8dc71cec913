"""Where a number came from: the package and its engines' versions, the git commit, the model's digest,
the score's version and the task files' versions and digests — one record, stamped on every result a
command writes (leaderboard cells and boards, reproductions, rollouts, validation reports, recordings'
metadata)."""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from exo_hri_bench import __version__

#: The distributions whose versions move results (engines, learners, the statistics).
DEPENDENCIES = ("mujoco", "dm-control", "gymnasium", "numpy", "scipy", "pin", "torch", "stable-baselines3", "rliable")


@functools.cache
def git_commit() -> str:
    """The commit of the package's source tree, or ``"unknown"`` outside a git checkout."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions() -> dict[str, str]:
    """This package's version, Python's and each of :data:`DEPENDENCIES`' (``"missing"`` if absent)."""
    out = {"exo_hri_bench": __version__, "python": platform.python_version()}
    for dist in DEPENDENCIES:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "missing"
    return out


def machine() -> dict:
    """What ran it: the platform string and the CPUs this process may use (speed results name it)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count()
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(), "cpus": cpus}


@functools.cache
def model_digest() -> str:
    """Digest of the default scene's compiled MJCF and the MuJoCo version: a change to the model
    files, the scene builder's output or the engine invalidates stored results. Changes to the
    library's Python (the user, the loop) are not seen: that is what :func:`git_commit` is for."""
    import mujoco

    from exo_hri_bench.model.scene import build_scene

    text = build_scene().to_xml_string() + mujoco.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def task_versions(tasks) -> dict[str, dict]:
    """Per physics task name: its file's version and its files' digest."""
    from exo_hri_bench.specs.taskspec import load_task, task_file_digest

    out = {}
    for name in sorted(set(tasks)):
        spec = load_task(name)
        out[name] = {"version": spec.version, "digest": task_file_digest(name, spec)}
    return out


def record(tasks=()) -> dict:
    """The provenance of a result over physics ``tasks``: ``package_version``, ``git_commit``,
    ``mujoco_version``, ``versions`` (every dependency's), ``machine``, ``model_digest``, ``score_version`` and
    ``task_versions`` (name → version; ``task_digests`` name → digest)."""
    from exo_hri_bench.icpg.metrics import SCORE_VERSION

    v, tv = versions(), task_versions(tasks)
    return {"package_version": __version__, "git_commit": git_commit(), "mujoco_version": v["mujoco"],
            "versions": v, "machine": machine(), "model_digest": model_digest(), "score_version": SCORE_VERSION,
            "task_versions": {k: t["version"] for k, t in tv.items()},
            "task_digests": {k: t["digest"] for k, t in tv.items()}}
