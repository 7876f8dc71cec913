"""A leaderboard's report: rows with 95 % intervals, the yardstick comparison, the sample-efficiency
table, and the Markdown, CSV, JSON and HTML outputs."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
from pathlib import Path
from typing import Any

from exo_hri_bench import __version__
from exo_hri_bench.io import atomic_write, jsonable
from exo_hri_bench.leaderboard.cells import DEFAULT_BUDGET, ROW_METRICS, Cell, _git_commit, bad_scores
from exo_hri_bench.plots import plot_leaderboard
from exo_hri_bench.stats import mean_ci

log = logging.getLogger(__name__)


def _learner_seeds(p: dict) -> str:
    """`` (learners: 5)`` where some agents ran on more seeds than the board's."""
    more = {n for a, n in p.get("seeds_per_agent", {}).items() if n > len(p["seeds"])}
    return f" (learners: {', '.join(map(str, sorted(more)))})" if more else ""


def provenance(cells: list[Cell], seeds: int) -> dict[str, Any]:
    import mujoco

    from exo_hri_bench.specs.taskspec import load_task

    tasks = sorted({c.task for c in cells})
    return {"package_version": __version__, "git_commit": _git_commit(), "mujoco_version": mujoco.__version__,
            "task_versions": {t: load_task(t).version for t in tasks}, "seeds": list(range(seeds)),
            "seeds_per_agent": {a: len({c.seed for c in cells if c.agent == a})
                                for a in sorted({c.agent for c in cells})},
            "budget_steps": cells[0].budget_steps if cells else None,
            "budgets": sorted({c.budget_steps for c in cells}),
            "config_hash": hashlib.sha256("".join(c.config_hash() for c in cells).encode()).hexdigest()[:16]}


def aggregate(results: list[dict], agents: list[str], tasks: list[str]) -> dict[str, Any]:
    """One row per (agent, task, budget): mean and 95 % CI of every metric over seeds and users, and
    ranks among the rows of the same task and budget."""
    for r in results:
        if r["status"] == "ok" and (bad := bad_scores(r)):
            raise ValueError(f"cell {r.get('key')}: episodes {bad[:5]} have scores that are not numbers in [0, 100]")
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
                stat = mean_ci([e.get(name) for e in eps], seed=i)  # cells older than a metric lack it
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
        _pair_with_acpg(task_rows, [r for r in results if r["cell"]["task"] == task
                                    and r["cell"].get("budget_steps", DEFAULT_BUDGET) == budget])
        rows += task_rows
    return {"rows": rows, "score": "100·(0.5·reached + 0.5·exp(−IAE / 0.5 rad)), per episode; mean over "
            "seeds and held-out users; 95 % percentile-bootstrap CI"}


def _episode_scores(results: list[dict], agent: str) -> dict[tuple, float]:
    """An agent's score per held-out episode, keyed by what defines the episode (its seed and user)."""
    return {(e.get("eval_seed"), e.get("user_index")): e["score"] for r in results
            if r["cell"]["agent"] == agent and r["status"] == "ok" for e in r["episodes"]
            if e.get("eval_seed") is not None and e.get("score") is not None}


def _pair_with_acpg(task_rows: list[dict], results: list[dict]) -> None:
    """``delta_acpg`` on each row: the mean of (score − the ACPG's score) over the held-out episodes
    both met (same seed, user, schedule and noise), with a paired 95 % bootstrap interval, and
    ``beats_acpg_paired`` when that interval lies above 0. Pairing removes the episodes' own spread,
    which dominates the unpaired intervals; episodes the ACPG did not run (a learner's extra seeds)
    are left out and ``delta_acpg_pairs`` counts the rest. None without an ACPG row. Also
    ``beats_acpg``: the row's own 95 % interval lies above the ACPG's (unpaired, intervals apart)."""
    acpg = _episode_scores(results, "acpg")
    acpg_row = next((r for r in task_rows if r["agent"] == "acpg" and r["score"] is not None), None)
    for r in task_rows:
        # Issue 17's target reads unpaired: the row's interval above the ACPG's, intervals apart.
        r["beats_acpg"] = (None if acpg_row is None or r is acpg_row or r["privileged"] or r["score"] is None
                           else bool(r["score_ci_low"] > acpg_row["score_ci_high"]))
        mine = _episode_scores(results, r["agent"]) if acpg and r["agent"] != "acpg" else {}
        diffs = [mine[k] - acpg[k] for k in sorted(mine.keys() & acpg.keys(), key=repr)]
        stat = mean_ci(diffs, seed=len(ROW_METRICS))
        r["delta_acpg"], r["delta_acpg_pairs"] = stat["mean"], stat["n"]
        r["delta_acpg_ci_low"], r["delta_acpg_ci_high"] = stat["ci_low"], stat["ci_high"]
        r["beats_acpg_paired"] = (None if stat["mean"] is None or r["privileged"] or stat["n"] < 2
                                  else bool(stat["ci_low"] > 0))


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


def markdown(board: dict) -> str:
    p = board["provenance"]
    budgets = sorted({r.get("budget_steps", p["budget_steps"]) for r in board["rows"]})  # the rows' own
    lines = ["# exo-hri-bench leaderboard", "",
             f"package {p['package_version']} · commit {p['git_commit'][:12]} · mujoco {p['mujoco_version']} · "
             f"seeds {p['seeds']}{_learner_seeds(p)} · budget{'s' if len(budgets) > 1 else ''} "
             f"{', '.join(map(str, budgets))} steps · "
             f"config {p['config_hash']}", "",
             f"Score: {board['score']}. Privileged rows (†) read hidden state: upper bounds, not ranked. "
             "'outside band': the part of the steady IAE beyond the user's band, the only part a user who "
             "relaxes inside the band signals (the rest no observation or deployable reward carries).", ""]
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


def _signed(x: float) -> str:
    """``x`` to one decimal with its sign; a value that rounds to zero prints "+0.0", never "-0.0"."""
    return f"{round(x, 1) + 0.0:+.1f}"


def _delta(r: dict) -> str:
    if r.get("delta_acpg") is None:
        return "—"
    return (f"{_signed(r['delta_acpg'])} [{_signed(r['delta_acpg_ci_low'])}, {_signed(r['delta_acpg_ci_high'])}] "
            f"({r['delta_acpg_pairs']})")


def _task_table(task_rows: list[dict]) -> list[str]:
    lines = ["| rank | agent | score [95 % CI] | Δ ACPG [paired CI] | success | reached | steady IAE | outside band "
             "| time to band (s) | effort ∫a² | jumps | peak τ (N·m) | failed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(task_rows, key=lambda r: (r["rank"] is None, r["rank"] or 0)):
        name = r["agent"] + (" †" if r["privileged"] else "")
        lines.append(
            f"| {r['rank'] or '—'} | {name} | {_fmt(r['score'], 1)} [{_fmt(r['score_ci_low'], 1)}, "
            f"{_fmt(r['score_ci_high'], 1)}] | {_delta(r)} | {_fmt(r['success'])} | {_fmt(r['reached_fraction'])} | "
            f"{_fmt(r['steady_iae'], 3)} | {_fmt(r.get('steady_iae_outside_band'), 3)} | "
            f"{_fmt(r['mean_time_to_band_s'])} | "
            f"{_fmt(r['user_effort_activation'])} | "
            f"{_fmt(r['interaction_jumps'], 1)} | {_fmt(r['peak_interaction_torque_nm'], 1)} | "
            f"{r['failed_cells']}/{r['cells']} |")
    if any(r.get("beats_acpg") is not None for r in task_rows):
        beaters = [r["agent"] for r in task_rows if r.get("beats_acpg")]
        lines += ["", "Above the ACPG with 95 % intervals apart: " + (", ".join(beaters) if beaters else "none")]
    if any(r.get("beats_acpg_paired") is not None for r in task_rows):
        beaters = [r["agent"] for r in task_rows if r.get("beats_acpg_paired")]
        lines += ["", "Above the ACPG on the same held-out episodes (paired 95 % interval of the difference above 0): "
                  + (", ".join(beaters) if beaters else "none")]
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

    md = markdown(board)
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
    atomic_write(out / "leaderboard.md", markdown(board))
    images = plot_leaderboard(board, results or [], out) if plots else []
    atomic_write(out / "index.html", _html(board, images))
