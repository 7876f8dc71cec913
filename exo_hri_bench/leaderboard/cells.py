"""A leaderboard's cells: (agent, task, budget, seed), each trained and evaluated by :func:`run_cell`, stored
with a digest of its content and reloaded only when its configuration and digest match."""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import traceback
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench import __version__
from exo_hri_bench.control.runner import Trace, run_episode
from exo_hri_bench.icpg.metrics import SCORE_VERSION, paper_score
from exo_hri_bench.io import jsonable
from exo_hri_bench.provenance import git_commit, model_digest

log = logging.getLogger(__name__)


DEFAULT_BUDGET = 1500
#: Held-out episodes per cell. Ten, not three: a row's interval and its paired difference with the
#: ACPG come from these episodes, and at three per seed a real 2-point difference was lost in the
#: episodes' own spread. The first k of n episodes are the k of a shorter run (same seeds).
EVAL_EPISODES = 10
#: Training seeds of every agent's cells by default: a seed is one training run, the unit of every
#: interval, and fewer than ten leave a learner's interval to luck (issue #32 measured TD3 at 38.2 on
#: seeds 0–4 and 22.5 on seeds 100–109 of one configuration).
SEEDS = 10
BACKENDS = ("local", "ray")
#: Per-episode metrics aggregated in every row: the score and its parts first (docs/scoring.md; each
#: a mean over the episode's segments), then the user's effort, the return and diagnostics.
ROW_METRICS = ("score", "time_in_band", "settled", "error_outside_band_rad_s", "time_to_settle_s",
               "effort_activation", "effort_work_w", "return", "paper_score", "steady_iae", "interaction_jumps",
               "peak_interaction_torque_nm", "safety_violations", "smoothness_rms_omega_ddot",
               "tracking_error_max_deg", "tracking_error_rms_deg", "energy_estimation_error_j")
#: The row metrics whose interval a row carries (the others: the mean over seeds only).
INTERVAL_METRICS = ("score", "time_in_band", "settled", "error_outside_band_rad_s", "effort_activation")


@dataclass(frozen=True)
class Cell:
    agent: str
    task: str
    seed: int
    budget_steps: int = DEFAULT_BUDGET
    eval_episodes: int = EVAL_EPISODES
    action_mode: str = "energy"

    @property
    def key(self) -> str:
        return f"{self.agent.replace(':', '.')}__{self.task}__b{self.budget_steps}__seed{self.seed}"

    def config(self) -> dict[str, Any]:
        from exo_hri_bench.specs.taskspec import load_task, task_file_digest

        spec = load_task(self.task)
        return {**asdict(self), "task_version": spec.version, "task_digest": task_file_digest(self.task, spec),
                "package_version": __version__, "model_digest": model_digest(), "score_version": SCORE_VERSION}

    def config_hash(self) -> str:
        return hashlib.sha256(json.dumps(self.config(), sort_keys=True).encode()).hexdigest()[:16]


def _eval_seeds(task: str, seed: int, n: int) -> list[int]:
    salt = int(hashlib.sha256(task.encode()).hexdigest()[:8], 16)
    return [int(s) for s in np.random.SeedSequence([seed, salt]).generate_state(n)]


def cohort_runs(task: str, seed: int, n_users: int, episodes: int) -> list[tuple[int, dict]]:
    """(episode seed, reset options) of a cohort cell: the held-out users in turn, each
    ⌈episodes / n_users⌉ times, so no user counts more than another; the first ``n_users`` runs are
    every user once with the seeds of a one-pass evaluation."""
    rounds = max(1, math.ceil(episodes / n_users))
    seeds = _eval_seeds(task, seed, rounds * n_users)
    return [(s, {"user_index": i % n_users}) for i, s in enumerate(seeds)]


def _episode(env, agent, seed: int, options: dict | None = None) -> tuple[dict, dict]:
    trace = Trace(("omega", "omega_desired"))
    result = run_episode(env, agent.act, seed, options, observers=[trace])
    first, info, total = trace.first, result.info, result.total_reward
    draw = {"schedule_rad_s": first["schedule_rad_s"], "segment_s": first["segment_s"],
            "band_rad_s": first["user"]["band_rad_s"], "strength": first["user"]["body"]["strength"]}
    m = info["episode_metrics"]
    w = m["wearer"]
    settled = [v for v in w["time_to_settle_s"] if v is not None]
    row = {
        "score": w["score"], **{k: _mean(w[k]) for k in ("time_in_band", "settled", "error_outside_band_rad_s",
                                                          "effort_activation", "effort_work_w")},
        "time_to_settle_s": float(np.mean(settled)) if settled else None,
        "segments": {k: w[k] for k in ("time_in_band", "settled", "error_outside_band_rad_s", "time_to_settle_s")},
        "paper_score": paper_score(m["time_to_band_s"], m["steady_iae"]), "steady_iae": m["steady_iae"],
        "return": total,
        "interaction_jumps": m["interaction_jumps"], "peak_interaction_torque_nm": m["peak_interaction_torque_nm"],
        "safety_violations": m["safety_violations"], "smoothness_rms_omega_ddot": m["smoothness_rms_omega_ddot"],
        "tracking_error_max_deg": m["tracking_error_deg"]["max_deg"],
        "tracking_error_rms_deg": m["tracking_error_deg"]["rms_deg"],
        "energy_estimation_error_j": m["energy_estimation_error_j"], "time_to_band_s": m["time_to_band_s"],
        "overshoot_rad_s": m["overshoot_rad_s"], "band_exits": m["band_exits"],
        "physics_error": m["physics_error"], "draw": draw,
    }
    return row, {"omega": trace.series["omega"], "omega_desired": trace.series["omega_desired"]}


def _mean(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def run_cell(cell: Cell, agents_dir: str | None = None) -> dict[str, Any]:
    """Train and evaluate one cell; never raises (a failure is recorded in the result). With
    ``agents_dir``, the trained agent is saved in ``agents_dir/<cell key>/`` (``validate --agent``
    reads such a folder)."""
    import time

    from baselines.registry import agent_class
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.specs.taskspec import load_task

    out: dict[str, Any] = {"cell": asdict(cell), "key": cell.key, "config_hash": cell.config_hash(),
                           "git_commit": git_commit(), "status": "ok", "error": None, "episodes": [],
                           "trajectory": None}
    t0 = time.perf_counter()
    try:
        spec = load_task(cell.task)
        agent = agent_class(cell.agent)()
        out["privileged"] = bool(getattr(agent, "privileged", False))
        agent.train(lambda: IndegoEnv(cell.task, split="train", action_mode=cell.action_mode),
                    cell.budget_steps, cell.seed)
        out["train_s"] = time.perf_counter() - t0
        if agents_dir is not None and callable(getattr(agent, "save", None)):
            agent.save(Path(agents_dir) / cell.key)
            out["saved_agent"] = str(Path(agents_dir) / cell.key)
        env = IndegoEnv(cell.task, split="test", action_mode=cell.action_mode)
        if spec.users is not None:  # every held-out user, equally often, at least eval_episodes in all
            runs = cohort_runs(cell.task, cell.seed, len(spec.heldout_users), cell.eval_episodes)
        else:
            runs = [(s, None) for s in _eval_seeds(cell.task, cell.seed, cell.eval_episodes)]
        for i, (s, options) in enumerate(runs):
            row, traj = _episode(env, agent, s, options)
            row["eval_seed"], row["user_index"] = s, (options or {}).get("user_index")
            out["episodes"].append(row)
            if i == 0:
                out["trajectory"] = traj
        env.close()
    except Exception as exc:  # a failed cell is a result, not a crash of the leaderboard
        out["status"], out["error"] = "failed", f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=6)
    out["wall_s"] = time.perf_counter() - t0
    return jsonable(out)


def validate_names(agents: Iterable[str], tasks: Iterable[str]) -> None:
    from baselines.registry import agent_class
    from exo_hri_bench.specs.taskspec import TASK_FILES

    for kind, names in (("agent", agents), ("task", tasks)):
        names = list(names)
        if not names:
            raise ValueError(f"no {kind} given")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:  # two rows of one agent would rank it against itself
            raise ValueError(f"{kind}(s) {twice} listed more than once")
    for t in tasks:
        if t not in TASK_FILES:
            raise ValueError(f"unknown task {t!r}; valid: {sorted(TASK_FILES)}")
    for a in agents:
        agent_class(a)  # raises listing the valid names


def content_digest(res: dict) -> str:
    """SHA-256 (16 hex) of a cell result's content, its own digest field left out.

    An unkeyed checksum: it catches accidents — a truncated write, a hand edit that forgot the
    digest, a file from another run — not tampering (anyone can recompute it). A published board is
    checked by recomputing a sample of its cells (``leaderboard --verify N``: a cell is a pure
    function of its configuration, so the recomputed scores must equal the stored ones)."""
    body = {k: v for k, v in res.items() if k != "content_digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def with_digest(res: dict) -> dict:
    return {**res, "content_digest": content_digest(res)}


def bad_scores(res: dict) -> list[int]:
    """The indices of a cell's episodes whose score is not a finite number in [0, 100] (a NaN would
    vanish from a mean whose row still counts it)."""
    return [i for i, e in enumerate(res.get("episodes", ()))
            if not (isinstance(e.get("score"), int | float) and not isinstance(e.get("score"), bool)
                    and math.isfinite(e["score"]) and 0.0 <= e["score"] <= 100.0)]


#: Fields every stored cell has, with their types: what aggregate() reads.
_CELL_FIELDS = {"cell": dict, "key": str, "config_hash": str, "status": str, "episodes": list,
                "content_digest": str}


def load_cell(path: Path, cell: Cell) -> dict | None:
    """The stored result of ``cell`` when it is intact and of the same configuration; ``None`` when it
    must be (re)computed. A file that is not an intact cell is moved to ``cells/rejected/``, logged."""
    if not path.exists() and not path.is_symlink():
        return None
    why = None
    try:
        res = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        why, res = f"unreadable ({type(exc).__name__})", None
    if why is None:
        if not isinstance(res, dict) or any(not isinstance(res.get(k), t) for k, t in _CELL_FIELDS.items()):
            why = "not a leaderboard cell (fields missing or of the wrong type)"
        elif res["content_digest"] != content_digest(res):
            why = "its content does not match its digest (edited after it was written)"
        elif res["key"] != cell.key or not all(isinstance(e, dict) and "score" in e for e in res["episodes"]):
            why = "not a cell of this key, or malformed episodes"
        elif (bad := bad_scores(res)):
            why = f"holding scores that are not numbers in [0, 100] (episodes {bad[:5]})"
    if why is not None:
        rejected = path.parent / "rejected"
        rejected.mkdir(exist_ok=True)
        dest = rejected / f"{path.name}.{os.getpid()}.{len(list(rejected.iterdir()))}"
        os.replace(path, dest)
        log.warning("leaderboard cell %s is %s: moved to %s and recomputed", path, why, dest)
        return None
    return res if res["config_hash"] == cell.config_hash() else None
