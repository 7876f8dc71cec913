"""Running a leaderboard's cells: a local process pool (workers die with the parent) or Ray tasks; resuming
from the cells already stored."""

from __future__ import annotations

import functools
import json
import logging
import os
from pathlib import Path
from typing import Any

from exo_hri_bench.io import atomic_write
from exo_hri_bench.leaderboard.cells import (
    BACKENDS,
    DEFAULT_BUDGET,
    EVAL_EPISODES,
    Cell,
    load_cell,
    run_cell,
    validate_names,
    with_digest,
)
from exo_hri_bench.leaderboard.report import aggregate, provenance, write_outputs

log = logging.getLogger(__name__)


def _execute(cells: list[Cell], backend: str, workers: int, address: str | None, on_result, progress: bool,
             agents_dir: str | None = None):
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), desc="leaderboard cells", unit="cell")
    if backend == "local":
        if workers <= 1:
            for c in cells:
                on_result(run_cell(c, agents_dir))
                bar and bar.update(1)
        else:
            import multiprocessing

            # spawn: MuJoCo, OpenGL and torch do not survive fork reliably. Pool.__exit__ terminates
            # the workers (Ctrl-C, or SIGTERM turned into SystemExit); each worker also dies when this
            # process does, even by SIGKILL (_die_with_parent).
            ctx = multiprocessing.get_context("spawn")
            with _sigterm_exits(), ctx.Pool(workers, initializer=_die_with_parent, initargs=(os.getpid(),)) as pool:
                try:
                    for res in pool.imap_unordered(functools.partial(run_cell, agents_dir=agents_dir), cells):
                        on_result(res)
                        bar and bar.update(1)
                except BaseException:
                    # Ctrl-C or SIGTERM mid-run: kill the workers outright before the pool's terminate,
                    # which otherwise waits on them (a worker still importing can hold it up)
                    for proc in multiprocessing.active_children():
                        proc.kill()
                    raise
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
            pending = [remote.remote(c, agents_dir) for c in cells]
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


def run_leaderboard(agents: list[str], tasks: list[str], seeds: int | list[int], out_dir: str | Path,
                    budget_steps: int = DEFAULT_BUDGET, backend: str = "local", workers: int | None = None,
                    eval_episodes: int = EVAL_EPISODES, address: str | None = None, progress: bool = True,
                    plots: bool = True, budgets: list[int] | None = None, save_agents: bool = False) -> dict[str, Any]:
    """Run (or resume) the leaderboard and write its tables, plots and page into ``out_dir``.
    ``seeds`` is a count (seeds 0 … n − 1) or the training seeds themselves; every agent runs on all
    of them, and a seed is one training run, the unit of every interval (:mod:`.intervals`). With
    ``budgets`` (training steps, several), every cell is run at each budget: the rows gain a budget and
    the outputs a sample-efficiency table and a score-vs-budget plot per task.
    ``save_agents``: every cell run now saves its trained agent in ``out_dir/agents/<cell key>/``."""
    budgets = sorted(set(budgets)) if budgets else [budget_steps]
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {list(BACKENDS)}")
    seed_list = list(range(seeds)) if isinstance(seeds, int) and not isinstance(seeds, bool) else list(seeds)
    if not seed_list or len(set(seed_list)) != len(seed_list) or not all(
            isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**31 for s in seed_list):
        raise ValueError(f"seeds must be a count >= 1 or distinct ints in [0, 2**31) (got {seeds!r})")
    if min(budgets) < 0 or eval_episodes < 1:
        raise ValueError("eval_episodes must be >= 1 and budgets >= 0")
    validate_names(agents, tasks)

    out = Path(out_dir)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    cells = [Cell(a, t, s, b, eval_episodes) for b in budgets for t in tasks for a in agents for s in seed_list]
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
    _execute(todo, backend, workers, address, on_result, progress,
             str(out / "agents") if save_agents else None)
    board = aggregate([results[c.key] for c in cells], agents, tasks)
    board["provenance"] = provenance(cells, seed_list)
    # the commits the cells were computed at (a resumed leaderboard may span several)
    board["provenance"]["cell_commits"] = sorted({results[c.key].get("git_commit", "unknown") for c in cells})
    write_outputs(board, out, plots=plots, results=[results[c.key] for c in cells])
    return board
