"""Leaderboards: every agent trained on each task's training users, scored on its held-out users.

A *cell* is (agent, task, seed). It trains the agent on the task's training split within the step
budget, then runs ``eval_episodes`` evaluation episodes: test-split episodes, or for ``cohort`` the
held-out users in turn, each equally often (:func:`cohort_runs`). Evaluation seeds depend on (task, seed)
only, so every agent meets the same users, schedules and sensor noise.

Each finished cell is written at once (atomically) to ``<out>/cells/`` with a digest of its own
content; a rerun reuses cells whose configuration hash and content digest match and computes only the
rest, so an interrupted leaderboard resumes. A cell that cannot be read, fails its digest (edited by
hand) or is not a cell is named in the log, moved to ``<out>/cells/rejected/`` and recomputed.
Workers die with the leaderboard's process (Ctrl-C, SIGTERM, or SIGKILL of the parent). Cells
run in a local process pool or as Ray tasks; a cell is a pure function of its configuration, so
both give identical numbers. An agent that raises (or returns NaN, which the env refuses) becomes a
failed cell with its error; the rest completes.

**Score** (per episode, 0–100, higher is better; :func:`~exo_hri_bench.icpg.metrics.wearer_score`,
docs/scoring.md): per segment ``100·(0.5·time in band + 0.5·settled)``, time in band counted after a
settling allowance and ``settled`` the share of the segment spent in the band to its end, mean over
segments. A row is the mean over training seeds; every interval is over seeds, stratified by
held-out user (:mod:`~exo_hri_bench.leaderboard.intervals`, rliable). Rows are ranked by score;
privileged agents (the oracle) are upper bounds, not ranked; the probes
(:data:`baselines.registry.PROBES`) are the bar a row must clear.
"""

import importlib

#: Where each public name lives; loaded on first use so that reading a constant (the CLI's defaults)
#: does not import the statistics and plotting stack.
_WHERE = {
    **dict.fromkeys(("BACKENDS", "DEFAULT_BUDGET", "EVAL_EPISODES", "INTERVAL_METRICS", "ROW_METRICS", "SEEDS", "Cell",
                     "cohort_runs", "content_digest", "load_cell", "run_cell", "validate_names",
                     "with_digest"), "exo_hri_bench.leaderboard.cells"),
    **dict.fromkeys(("RAY_CONNECT_TIMEOUT_S", "check_ray_address", "run_leaderboard"),
                    "exo_hri_bench.leaderboard.execution"),
    **dict.fromkeys(("BLIND_BOUND", "aggregate", "provenance", "write_outputs"), "exo_hri_bench.leaderboard.report"),
    "wearer_score": "exo_hri_bench.icpg.metrics",
    "verify_board": "exo_hri_bench.leaderboard.verify",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'exo_hri_bench.leaderboard' has no attribute {name!r}")
    return getattr(importlib.import_module(_WHERE[name]), name)
