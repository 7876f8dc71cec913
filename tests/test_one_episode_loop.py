"""One episode loop: ``control/runner.py: run_episode`` is the only code that steps an env or an episode
in a loop, outside the env adapters. A loop anywhere else that calls ``<env>.step(...)`` or runs agent
periods is a second loop to keep in step with the first (they drifted apart before: two functions
named ``rollout``, two named ``run_episode``, patched methods)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The loop itself; the episode's own warm-up walk (periods before t = 0, inside reset); and the fuzz
#: harness, whose loop sends one crafted action at a time (a refused one must leave the env working)
#: rather than running an episode.
ALLOWED = {"exo_hri_bench/control/runner.py", "exo_hri_bench/control/episode.py", "exo_hri_bench/perf/fuzz.py"}


def _steps_an_env(call: ast.Call) -> bool:
    f = call.func
    if not isinstance(f, ast.Attribute):
        return False
    if f.attr in ("run_agent_period", "_period"):
        return True
    if f.attr != "step":
        return False
    owner = f.value
    name = owner.attr if isinstance(owner, ast.Attribute) else getattr(owner, "id", "")
    return "env" in name.lower() or name in ("episode", "ep", "loop", "lp")


def loops_stepping_envs(path: Path) -> list[int]:
    lines = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.For | ast.While):
            if any(isinstance(n, ast.Call) and _steps_an_env(n) for n in ast.walk(node)):
                lines.append(node.lineno)
    return lines


def test_run_episode_is_the_only_episode_loop():
    found = {}
    for folder in ("exo_hri_bench", "baselines"):
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            if rel in ALLOWED:
                continue
            lines = loops_stepping_envs(path)
            if lines:
                found[rel] = lines
    assert not found, f"episode loops besides run_episode: {found}"


def test_the_check_sees_a_loop():
    """The check is not blind: the loop it allows is one it finds."""
    assert loops_stepping_envs(ROOT / "exo_hri_bench/control/runner.py")
