"""Leaderboards: every agent trained on each task's training users, scored on its held-out users.

A *cell* is (agent, task, seed). It trains the agent on the task's training split within the step
budget, then runs the evaluation episodes: every held-out user once for ``cohort``, and
``eval_episodes`` test-split episodes for the other tasks. Evaluation seeds depend on (task, seed)
only, so every agent meets the same users, schedules and sensor noise.

Each finished cell is written at once (atomically) to ``<out>/cells/`` with a digest of its own
content; a rerun reuses cells whose configuration hash and content digest match and computes only the
rest, so an interrupted leaderboard resumes. A cell that cannot be read, fails its digest (edited by
hand) or is not a cell is named in the log, moved to ``<out>/cells/rejected/`` and recomputed.
Workers die with the leaderboard's process (Ctrl-C, SIGTERM, or SIGKILL of the parent). Cells
run in a local process pool or as Ray tasks; a cell is a pure function of its configuration, so
both give identical numbers. An agent that raises (or returns NaN, which the env refuses) becomes a
failed cell with its error; the rest completes.

**Score** (per episode, 0–100, higher is better)::

    score = 100 · (0.5 · reached + 0.5 · exp(−IAE / 0.5 rad))

with ``reached`` the fraction of schedule segments whose band was reached and held (time to band
not None) and IAE the steady-state integral of |ω − ω_d| (metrics.py). Rows are ranked by the mean
score; privileged agents (the oracle) are shown as upper bounds and not ranked.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import logging
import os
import subprocess
import traceback
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench import __version__
from exo_hri_bench.icpg.metrics import IAE_SCALE_RAD, episode_score  # noqa: F401  (the score, re-exported)
from exo_hri_bench.io import atomic_write, jsonable
from exo_hri_bench.plots import plot_leaderboard
from exo_hri_bench.stats import mean_ci

log = logging.getLogger(__name__)

DEFAULT_BUDGET = 3000
EVAL_EPISODES = 3
BACKENDS = ("local", "ray")
#: Per-episode metrics aggregated in every row (name -> how to read it from an episode).
ROW_METRICS = ("score", "success", "reached_fraction", "steady_iae", "mean_time_to_band_s", "return",
               "user_effort_activation", "user_effort_work_j", "interaction_jumps", "peak_interaction_torque_nm",
               "safety_violations", "smoothness_rms_omega_ddot", "tracking_error_max_deg", "tracking_error_rms_deg",
               "energy_estimation_error_j")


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
                "package_version": __version__, "model_digest": model_digest()}

    def config_hash(self) -> str:
        return hashlib.sha256(json.dumps(self.config(), sort_keys=True).encode()).hexdigest()[:16]


@functools.cache
def model_digest() -> str:
    """Digest of the default scene's compiled MJCF and the MuJoCo version: a change to the model
    files, the scene builder's output or the engine (an integrator, a stiffness) invalidates stored
    cells. Changes to the library's Python (the user, the loop) are not seen: each cell records its
    git commit, and the board lists the commits its cells came from."""
    import mujoco

    from exo_hri_bench.model.scene import build_scene

    text = build_scene().to_xml_string() + mujoco.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _eval_seeds(task: str, seed: int, n: int) -> list[int]:
    salt = int(hashlib.sha256(task.encode()).hexdigest()[:8], 16)
    return [int(s) for s in np.random.SeedSequence([seed, salt]).generate_state(n)]


def _episode(env, agent, seed: int, options: dict | None = None) -> tuple[dict, dict]:
    obs, info = env.reset(seed=seed, options=options)
    total, done, omega, omega_d = 0.0, False, [], []
    while not done:
        obs, r, term, trunc, info = env.step(agent.act(obs, info))
        total += r
        omega.append(info["omega"])
        omega_d.append(info["omega_desired"])
        done = term or trunc
    m = info["episode_metrics"]
    ttb = m["time_to_band_s"]
    reached = [v for v in ttb if v is not None]
    row = {
        "score": episode_score(ttb, m["steady_iae"]), "success": float(m["success"]),
        "reached_fraction": float(np.mean([v is not None for v in ttb])), "steady_iae": m["steady_iae"],
        "mean_time_to_band_s": float(np.mean(reached)) if reached else None, "return": total,
        "user_effort_activation": m["user_effort_activation"], "user_effort_work_j": m["user_effort_work_j"],
        "interaction_jumps": m["interaction_jumps"], "peak_interaction_torque_nm": m["peak_interaction_torque_nm"],
        "safety_violations": m["safety_violations"], "smoothness_rms_omega_ddot": m["smoothness_rms_omega_ddot"],
        "tracking_error_max_deg": m["tracking_error_deg"]["max_deg"],
        "tracking_error_rms_deg": m["tracking_error_deg"]["rms_deg"],
        "energy_estimation_error_j": m["energy_estimation_error_j"], "time_to_band_s": ttb,
        "overshoot_rad_s": m["overshoot_rad_s"], "band_exits": m["band_exits"],
        "physics_error": m["physics_error"],
    }
    return row, {"omega": omega, "omega_desired": omega_d}


def run_cell(cell: Cell) -> dict[str, Any]:
    """Train and evaluate one cell; never raises (a failure is recorded in the result)."""
    import time

    from baselines.registry import agent_class
    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.specs.taskspec import load_task

    out: dict[str, Any] = {"cell": asdict(cell), "key": cell.key, "config_hash": cell.config_hash(),
                           "git_commit": _git_commit(), "status": "ok", "error": None, "episodes": [],
                           "trajectory": None}
    t0 = time.perf_counter()
    try:
        spec = load_task(cell.task)
        agent = agent_class(cell.agent)()
        out["privileged"] = bool(getattr(agent, "privileged", False))
        agent.train(lambda: IndegoEnv(cell.task, split="train", action_mode=cell.action_mode),
                    cell.budget_steps, cell.seed)
        out["train_s"] = time.perf_counter() - t0
        env = IndegoEnv(cell.task, split="test", action_mode=cell.action_mode)
        if spec.users is not None:  # every held-out user once
            runs = [(s, {"user_index": i}) for i, s in
                    enumerate(_eval_seeds(cell.task, cell.seed, len(spec.heldout_users)))]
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


def _validate(agents: Iterable[str], tasks: Iterable[str]) -> None:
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


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _execute(cells: list[Cell], backend: str, workers: int, address: str | None, on_result, progress: bool):
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), desc="leaderboard cells", unit="cell")
    if backend == "local":
        if workers <= 1:
            for c in cells:
                on_result(run_cell(c))
                bar and bar.update(1)
        else:
            import multiprocessing

            # spawn: MuJoCo, OpenGL and torch do not survive fork reliably. Pool.__exit__ terminates
            # the workers (Ctrl-C, or SIGTERM turned into SystemExit); each worker also dies when this
            # process does, even by SIGKILL (_die_with_parent).
            ctx = multiprocessing.get_context("spawn")
            with _sigterm_exits(), ctx.Pool(workers, initializer=_die_with_parent, initargs=(os.getpid(),)) as pool:
                for res in pool.imap_unordered(run_cell, cells):
                    on_result(res)
                    bar and bar.update(1)
    else:
        import ray

        started = not ray.is_initialized()
        if started:
            if address and address != "auto":
                check_ray_address(address)
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     **({} if address else {"num_cpus": workers}))
        try:
            remote = ray.remote(num_cpus=1)(run_cell)
            pending = [remote.remote(c) for c in cells]
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                on_result(ray.get(done[0]))
                bar and bar.update(1)
        finally:
            if started:
                ray.shutdown()
    if bar:
        bar.close()


#: How long a Ray cluster's address may take to accept a connection before the run gives up (s).
RAY_CONNECT_TIMEOUT_S = 10.0


def check_ray_address(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Refuse a Ray address nothing listens on within ``timeout_s`` (ray.init itself waits for minutes)."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--address {address!r} must be host:port (or 'auto')")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(f"no Ray cluster reachable at {address} within {timeout_s:g} s ({exc})") from exc


def _die_with_parent(parent_pid: int) -> None:
    """Pool initializer: the kernel kills this worker when the leaderboard's process dies (Linux's
    PR_SET_PDEATHSIG; elsewhere a thread polls the parent's pid)."""
    import signal
    import sys
    import threading
    import time

    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class _sigterm_exits:
    """Within this block SIGTERM raises SystemExit (so ``with`` blocks clean up: the pool terminates its
    workers); the previous handler comes back after it."""

    def __enter__(self):
        import signal
        import threading

        self._prev = None
        if threading.current_thread() is threading.main_thread():
            self._prev = signal.signal(signal.SIGTERM, self._raise)
        return self

    @staticmethod
    def _raise(signum, frame):
        raise SystemExit(128 + signum)

    def __exit__(self, *exc):
        import signal

        if self._prev is not None:
            signal.signal(signal.SIGTERM, self._prev)
        return False


def run_leaderboard(agents: list[str], tasks: list[str], seeds: int, out_dir: str | Path,
                    budget_steps: int = DEFAULT_BUDGET, backend: str = "local", workers: int | None = None,
                    eval_episodes: int = EVAL_EPISODES, address: str | None = None, progress: bool = True,
                    plots: bool = True, budgets: list[int] | None = None) -> dict[str, Any]:
    """Run (or resume) the leaderboard and write its tables, plots and page into ``out_dir``. With
    ``budgets`` (training steps, several), every cell is run at each budget: the rows gain a budget and
    the outputs a sample-efficiency table and a score-vs-budget plot per task."""
    budgets = sorted(set(budgets)) if budgets else [budget_steps]
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {list(BACKENDS)}")
    if seeds < 1 or min(budgets) < 0 or eval_episodes < 1:
        raise ValueError("seeds and eval_episodes must be >= 1 and budgets >= 0")
    _validate(agents, tasks)
    out = Path(out_dir)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    cells = [Cell(a, t, s, b, eval_episodes) for b in budgets for t in tasks for a in agents for s in range(seeds)]
    results: dict[str, dict] = {}
    todo = []
    for c in cells:
        prev = load_cell(out / "cells" / f"{c.key}.json", c)
        if prev is not None:
            results[c.key] = prev
        else:
            todo.append(c)
    log.info("%d cells, %d to run, %d reused", len(cells), len(todo), len(results))

    def on_result(res: dict) -> None:
        results[res["key"]] = res
        atomic_write(out / "cells" / f"{res['key']}.json", json.dumps(with_digest(res), indent=1))

    workers = workers or min(2, os.cpu_count() or 1)
    _execute(todo, backend, workers, address, on_result, progress)
    board = aggregate([results[c.key] for c in cells], agents, tasks)
    board["provenance"] = provenance(cells, seeds)
    # the commits the cells were computed at (a resumed leaderboard may span several)
    board["provenance"]["cell_commits"] = sorted({results[c.key].get("git_commit", "unknown") for c in cells})
    write_outputs(board, out, plots=plots, results=[results[c.key] for c in cells])
    return board


def content_digest(res: dict) -> str:
    """SHA-256 (16 hex) of a cell result's content, its own digest field left out."""
    body = {k: v for k, v in res.items() if k != "content_digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def with_digest(res: dict) -> dict:
    return {**res, "content_digest": content_digest(res)}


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
    if why is not None:
        rejected = path.parent / "rejected"
        rejected.mkdir(exist_ok=True)
        dest = rejected / f"{path.name}.{os.getpid()}.{len(list(rejected.iterdir()))}"
        os.replace(path, dest)
        log.warning("leaderboard cell %s is %s: moved to %s and recomputed", path, why, dest)
        return None
    return res if res["config_hash"] == cell.config_hash() else None


def provenance(cells: list[Cell], seeds: int) -> dict[str, Any]:
    import mujoco

    from exo_hri_bench.specs.taskspec import load_task

    tasks = sorted({c.task for c in cells})
    return {"package_version": __version__, "git_commit": _git_commit(), "mujoco_version": mujoco.__version__,
            "task_versions": {t: load_task(t).version for t in tasks}, "seeds": list(range(seeds)),
            "budget_steps": cells[0].budget_steps if cells else None,
            "budgets": sorted({c.budget_steps for c in cells}),
            "config_hash": hashlib.sha256("".join(c.config_hash() for c in cells).encode()).hexdigest()[:16]}


def aggregate(results: list[dict], agents: list[str], tasks: list[str]) -> dict[str, Any]:
    """One row per (agent, task, budget): mean and 95 % CI of every metric over seeds and users, and
    ranks among the rows of the same task and budget."""
    rows = []
    budgets = sorted({r["cell"].get("budget_steps", DEFAULT_BUDGET) for r in results}) or [DEFAULT_BUDGET]
    for task, budget in ((t, b) for t in tasks for b in budgets):
        task_rows = []
        for agent in agents:
            cells = [r for r in results if r["cell"]["agent"] == agent and r["cell"]["task"] == task
                     and r["cell"].get("budget_steps", DEFAULT_BUDGET) == budget]
            eps = [e for r in cells if r["status"] == "ok" for e in r["episodes"]]
            row: dict[str, Any] = {"agent": agent, "task": task, "budget_steps": budget,
                                   "privileged": any(r.get("privileged") for r in cells),
                                   "cells": len(cells), "failed_cells": sum(r["status"] != "ok" for r in cells),
                                   "errors": sorted({r["error"] for r in cells if r["error"]}), "episodes": len(eps),
                                   "config_hashes": [r["config_hash"] for r in cells]}
            for i, name in enumerate(ROW_METRICS):
                stat = mean_ci([e[name] for e in eps], seed=i)
                row[name] = stat["mean"]
                row[f"{name}_ci_low"], row[f"{name}_ci_high"] = stat["ci_low"], stat["ci_high"]
            task_rows.append(row)
        ranked = sorted((r for r in task_rows if not r["privileged"] and r["score"] is not None),
                        key=lambda r: -r["score"])
        for i, r in enumerate(ranked):
            r["rank"] = i + 1
        for r in task_rows:
            r.setdefault("rank", None)
        _mark_yardstick_beaters(task_rows)
        rows += task_rows
    return {"rows": rows, "score": "100·(0.5·reached + 0.5·exp(−IAE / 0.5 rad)), per episode; mean over "
            "seeds and held-out users; 95 % percentile-bootstrap CI"}


def _mark_yardstick_beaters(task_rows: list[dict]) -> None:
    """``beats_yardsticks`` on each row of one task: its score's 95 % interval lies above both
    non-adaptive yardsticks' intervals (None when a yardstick is not on the board, for a yardstick,
    and for a privileged row, which is an upper bound, not a method)."""
    from baselines.registry import YARDSTICKS

    sticks = [r for r in task_rows if r["agent"] in YARDSTICKS and r["score"] is not None]
    bar = max((r["score_ci_high"] for r in sticks), default=None) if len(sticks) == len(YARDSTICKS) else None
    for r in task_rows:
        r["beats_yardsticks"] = (None if bar is None or r["agent"] in YARDSTICKS or r["score"] is None
                                 or r["privileged"] else bool(r["score_ci_low"] > bar))


def _fmt(x, digits=2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _markdown(board: dict) -> str:
    p = board["provenance"]
    budgets = sorted({r.get("budget_steps", p["budget_steps"]) for r in board["rows"]})  # the rows' own
    lines = ["# exo-hri-bench leaderboard", "",
             f"package {p['package_version']} · commit {p['git_commit'][:12]} · mujoco {p['mujoco_version']} · "
             f"seeds {p['seeds']} · budget{'s' if len(budgets) > 1 else ''} {', '.join(map(str, budgets))} steps · "
             f"config {p['config_hash']}", "",
             f"Score: {board['score']}. Privileged rows (†) read hidden state: upper bounds, not ranked.", ""]
    for task in dict.fromkeys(r["task"] for r in board["rows"]):
        lines += [f"## {task} (v{p['task_versions'][task]})", ""]
        if len(budgets) > 1:
            lines += _sample_efficiency(board["rows"], task, budgets)
        for budget in budgets:
            rows = [r for r in board["rows"] if r["task"] == task and r.get("budget_steps", budget) == budget]
            if len(budgets) > 1:
                lines += [f"### budget {budget} steps", ""]
            lines += _task_table(rows)
    return "\n".join(lines)


def _sample_efficiency(rows: list[dict], task: str, budgets: list[int]) -> list[str]:
    """Score [95 % CI] of each agent at each budget: how fast each learns."""
    out = ["Score by training budget (env steps):", "",
           "| agent | " + " | ".join(str(b) for b in budgets) + " |", "|---|" + "---|" * len(budgets)]
    for agent in dict.fromkeys(r["agent"] for r in rows if r["task"] == task):
        by_budget = {r["budget_steps"]: r for r in rows if r["task"] == task and r["agent"] == agent}
        cells = [f"{_fmt(by_budget[b]['score'], 1)} [{_fmt(by_budget[b]['score_ci_low'], 1)}, "
                 f"{_fmt(by_budget[b]['score_ci_high'], 1)}]" if b in by_budget else "—" for b in budgets]
        out.append(f"| {agent} | " + " | ".join(cells) + " |")
    return out + [""]


def _task_table(task_rows: list[dict]) -> list[str]:
    lines = ["| rank | agent | score [95 % CI] | success | reached | steady IAE | time to band (s) | effort ∫a² "
             "| jumps | peak τ (N·m) | failed |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(task_rows, key=lambda r: (r["rank"] is None, r["rank"] or 0)):
        name = r["agent"] + (" †" if r["privileged"] else "")
        lines.append(
            f"| {r['rank'] or '—'} | {name} | {_fmt(r['score'], 1)} [{_fmt(r['score_ci_low'], 1)}, "
            f"{_fmt(r['score_ci_high'], 1)}] | {_fmt(r['success'])} | {_fmt(r['reached_fraction'])} | "
            f"{_fmt(r['steady_iae'], 3)} | {_fmt(r['mean_time_to_band_s'])} | "
            f"{_fmt(r['user_effort_activation'])} | "
            f"{_fmt(r['interaction_jumps'], 1)} | {_fmt(r['peak_interaction_torque_nm'], 1)} | "
            f"{r['failed_cells']}/{r['cells']} |")
    if any(r.get("beats_yardsticks") is not None for r in task_rows):
        beaters = [r["agent"] for r in task_rows if r.get("beats_yardsticks")]
        lines += ["", "Beat both non-adaptive yardsticks (constant, fixed_gain_score; 95 % intervals apart): "
                  + (", ".join(beaters) if beaters else "none")]
    return lines + [""]


def _csv(board: dict) -> str:
    keys = [k for k in board["rows"][0] if k not in ("errors", "config_hashes")] + ["errors"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys + list(board["provenance"]), extrasaction="ignore")
    w.writeheader()
    prov = {k: json.dumps(v) if isinstance(v, dict | list) else v for k, v in board["provenance"].items()}
    for r in board["rows"]:
        w.writerow({**{k: r.get(k) for k in keys}, "errors": "; ".join(r["errors"]), **prov})
    return buf.getvalue()


def _html(board: dict, images: list[str]) -> str:
    import html

    md = _markdown(board)
    body = []
    for line in md.splitlines():
        if line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            task = line[3:].split(" ")[0]
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
            body += [f'<img src="{n}" alt="{n}">' for n in images if n.endswith(f"_{task}.png")]
        elif line.startswith("|---"):
            continue
        elif line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            tag = "th" if cells[0] in ("rank", "agent") else "td"
            body.append("<tr>" + "".join(f"<{tag}>{c}</{tag}>" for c in cells) + "</tr>")
        elif line:
            body.append(f"<p>{html.escape(line)}</p>")
    text, out, in_table = "\n".join(body), [], False
    for line in text.splitlines():  # wrap runs of rows in tables
        if line.startswith("<tr>") and not in_table:
            out.append("<table>")
            in_table = True
        if not line.startswith("<tr>") and in_table:
            out.append("</table>")
            in_table = False
        out.append(line)
    if in_table:
        out.append("</table>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}img{max-width:48%}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>exo-hri-bench leaderboard</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(out) + "\n</body></html>\n")


def write_outputs(board: dict, out: Path, plots: bool = True, results: list[dict] | None = None) -> None:
    atomic_write(out / "leaderboard.json", json.dumps(jsonable(board), indent=1))
    atomic_write(out / "leaderboard.csv", _csv(board))
    atomic_write(out / "leaderboard.md", _markdown(board))
    images = plot_leaderboard(board, results or [], out) if plots else []
    atomic_write(out / "index.html", _html(board, images))
