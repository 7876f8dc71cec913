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

import numpy as np

from exo_hri_bench.io import atomic_write, jsonable
from exo_hri_bench.leaderboard.cells import DEFAULT_BUDGET, INTERVAL_METRICS, ROW_METRICS, Cell, bad_scores
from exo_hri_bench.plots import plot_leaderboard
from exo_hri_bench.provenance import record

log = logging.getLogger(__name__)


def provenance(cells: list[Cell], seeds: list[int]) -> dict[str, Any]:
    return {**record({c.task for c in cells}),
            "seeds": list(seeds), "budget_steps": cells[0].budget_steps if cells else None,
            "budgets": sorted({c.budget_steps for c in cells}),
            "eval_episodes": cells[0].eval_episodes if cells else None,
            "config_hash": hashlib.sha256("".join(c.config_hash() for c in cells).encode()).hexdigest()[:16]}


#: A policy that reads no observation may score at most this share of the oracle–random range on a
#: ranking task (issue #32's bound; the board reports it per task).
BLIND_BOUND = 0.10
SCORE_DEFINITION = ("per segment, 100·(0.5·time in band after a 2 s settling allowance + 0.5·share of the segment "
                    "spent settled in the band to its end), mean over segments (docs/scoring.md); a row is the mean "
                    "over training seeds of each seed's mean over held-out users; 95 % stratified-bootstrap "
                    "interval over seeds (rliable)")


def _strata(cells: list[dict]) -> list:
    """The held-out users a row's cells met (None: a single-user task), in order."""
    return sorted({e.get("user_index") for c in cells for e in c["episodes"]}, key=lambda u: (u is None, u or 0))


def _agent_reads_observation(agent: str) -> bool:
    try:
        from baselines.registry import agent_class

        return bool(getattr(agent_class(agent), "reads_observation", True))
    except ValueError:
        return True


def aggregate(results: list[dict], agents: list[str], tasks: list[str]) -> dict[str, Any]:
    """One row per (agent, task, budget), the training run as the unit (:mod:`.intervals`): every
    metric's mean over seeds, intervals over seeds for the score and its parts, the rank among the
    rows of the same task and budget, the normalized score (random 0, oracle 1), the probability of
    improvement over the ACPG and over the best probe, and whether the row clears every probe."""
    from exo_hri_bench.leaderboard import intervals

    for r in results:
        if r["status"] == "ok" and (bad := bad_scores(r)):
            raise ValueError(f"cell {r.get('key')}: episodes {bad[:5]} have scores that are not numbers in [0, 100]")
    rows, matrices = [], {}
    budgets = sorted({r["cell"].get("budget_steps", DEFAULT_BUDGET) for r in results}) or [DEFAULT_BUDGET]
    for task, budget in ((t, b) for t in tasks for b in budgets):
        task_rows = []
        for agent in agents:
            cells = sorted((r for r in results if r["cell"]["agent"] == agent and r["cell"]["task"] == task
                            and r["cell"].get("budget_steps", DEFAULT_BUDGET) == budget),
                           key=lambda r: r["cell"]["seed"])
            ok = [r for r in cells if r["status"] == "ok"]
            strata = _strata(ok)
            row: dict[str, Any] = {"agent": agent, "task": task, "budget_steps": budget,
                                   "privileged": any(r.get("privileged") for r in cells),
                                   "reads_observation": _agent_reads_observation(agent),
                                   "cells": len(cells), "failed_cells": len(cells) - len(ok),
                                   "errors": sorted({r["error"] for r in cells if r["error"]}),
                                   "seeds": [r["cell"]["seed"] for r in ok],
                                   "episodes": sum(len(r["episodes"]) for r in ok),
                                   "config_hashes": [r["config_hash"] for r in cells]}
            runs = {name: intervals.run_matrix(ok, name, strata) for name in ROW_METRICS}
            for name, m in runs.items():
                row[name] = float(np.nanmean(m)) if m.size and not np.isnan(m).all() else None
            for name, est in zip(INTERVAL_METRICS, intervals.estimate_means([runs[n] for n in INTERVAL_METRICS]),
                                 strict=True):
                row[name], row[f"{name}_ci_low"], row[f"{name}_ci_high"] = est
            m = runs["score"]
            matrices[(agent, task, budget)] = m
            row["score_per_seed"] = [float(np.mean(x)) for x in m] if m.size and not np.isnan(m).any() else []
            task_rows.append(row)
        _rank(task_rows)
        _normalize(task_rows)
        _against_probes(task_rows, {a: matrices.get((a, task, budget)) for a in agents})
        rows += task_rows
    board = {"rows": rows, "score": SCORE_DEFINITION, "blind_bound": BLIND_BOUND,
             "blind_check": _blind_check(rows), "aggregate": _across_tasks(rows, matrices, agents, tasks, budgets)}
    return board


def _rank(task_rows: list[dict]) -> None:
    ranked = sorted((r for r in task_rows if not r["privileged"] and r["score"] is not None), key=lambda r: -r["score"])
    for i, r in enumerate(ranked):
        r["rank"] = i + 1
    for r in task_rows:
        r.setdefault("rank", None)


def _normalize(task_rows: list[dict]) -> None:
    """``normalized``: (score − random's) / (oracle's − random's), when both rows are on the board."""
    by = {r["agent"]: r for r in task_rows}
    lo, hi = (by.get("random") or {}).get("score"), (by.get("oracle") or {}).get("score")
    for r in task_rows:
        ok = lo is not None and hi is not None and hi > lo and r["score"] is not None
        r["normalized"] = (r["score"] - lo) / (hi - lo) if ok else None


def _against_probes(task_rows: list[dict], matrices: dict[str, np.ndarray | None]) -> None:
    """``above_probes``: the row's interval lies above every probe's (None for probes, privileged rows,
    and when a probe is missing); ``p_improve_acpg`` / ``p_improve_probe`` with intervals: the
    probability that a seed of this row beats a seed of the ACPG / of the best probe (by score)."""
    from baselines.registry import PROBES
    from exo_hri_bench.leaderboard import intervals

    probes = [r for r in task_rows if r["agent"] in PROBES and r["score"] is not None]
    complete = len(probes) == len(PROBES)
    bar = max((r["score_ci_high"] for r in probes), default=None) if complete else None
    best = max(probes, key=lambda r: r["score"])["agent"] if probes else None
    for i, r in enumerate(task_rows):
        r["best_probe"] = best
        r["above_probes"] = (None if bar is None or r["agent"] in PROBES or r["score"] is None or r["privileged"]
                             else bool(r["score_ci_low"] > bar))
        mine = matrices.get(r["agent"])
        for key, other in (("acpg", "acpg"), ("probe", best)):
            theirs = matrices.get(other) if other else None
            ok = mine is not None and theirs is not None and other != r["agent"] and mine.shape[1] == theirs.shape[1]
            p = (intervals.improvement(mine.mean(axis=1, keepdims=True), theirs.mean(axis=1, keepdims=True),
                                       seed=100 + i) if ok else (None, None, None))
            r[f"p_improve_{key}"], r[f"p_improve_{key}_ci_low"], r[f"p_improve_{key}_ci_high"] = p


def _blind_check(rows: list[dict]) -> dict[str, dict]:
    """Per task and budget: the highest normalized score of a policy that reads no observation, and
    whether it is within :data:`BLIND_BOUND`."""
    out: dict[str, dict] = {}
    for r in rows:
        if r["reads_observation"] or r["privileged"] or r["normalized"] is None or r["agent"] == "random":
            continue
        key = f"{r['task']}@{r['budget_steps']}"
        if key not in out or r["normalized"] > out[key]["normalized"]:
            out[key] = {"task": r["task"], "budget_steps": r["budget_steps"], "agent": r["agent"],
                        "normalized": r["normalized"], "met": bool(r["normalized"] <= BLIND_BOUND)}
    return out


def _across_tasks(rows: list[dict], matrices: dict, agents: list[str], tasks: list[str], budgets: list[int]
                  ) -> dict[str, Any]:
    """rliable's aggregates over the tasks, per budget: each agent's runs × tasks of normalized scores
    (each run's mean over users), for agents with the same seeds on every task."""
    from exo_hri_bench.leaderboard import intervals

    out: dict[str, Any] = {}
    for budget in budgets:
        norm: dict[str, np.ndarray] = {}
        by = {(r["agent"], r["task"]): r for r in rows if r["budget_steps"] == budget}
        for agent in agents:
            cols = []
            for task in tasks:
                m = matrices.get((agent, task, budget))
                lo, hi = (by.get(("random", task)) or {}).get("score"), (by.get(("oracle", task)) or {}).get("score")
                if m is None or np.isnan(m).any() or lo is None or hi is None or hi <= lo:
                    cols = None
                    break
                cols.append((m.mean(axis=1) - lo) / (hi - lo))
            if cols and len({len(c) for c in cols}) == 1 and not by[(agent, tasks[0])]["privileged"]:
                norm[agent] = np.stack(cols, axis=1)
        if norm:
            out[str(budget)] = {"tasks": list(tasks), "taus": list(intervals.PROFILE_TAUS),
                                "agents": intervals.aggregate_across_tasks(norm)}
    return out


def _fmt(x, digits=2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _seeds_text(seeds: list[int]) -> str:
    s = sorted(seeds)
    return f"{s[0]}–{s[-1]}" if s == list(range(s[0], s[-1] + 1)) and len(s) > 2 else ", ".join(map(str, s))


def markdown(board: dict) -> str:
    p = board["provenance"]
    budgets = sorted({r.get("budget_steps", p["budget_steps"]) for r in board["rows"]})  # the rows' own
    lines = ["# exo-hri-bench leaderboard", "",
             f"package {p['package_version']} · commit {p['git_commit'][:12]} · mujoco {p['mujoco_version']} · "
             f"score v{p.get('score_version', '?')} · training seeds {_seeds_text(p['seeds'])} "
             f"({len(p['seeds'])}) · {p.get('eval_episodes', '?')} held-out episodes per seed · "
             f"budget{'s' if len(budgets) > 1 else ''} {', '.join(map(str, budgets))} steps · "
             f"config {p['config_hash']}",
             "", f"Score: {board['score']}. Privileged rows (†) read hidden state: upper bounds, not ranked. "
             "Probes (◇) adapt nothing to the wearer; a ranked row means something only above all of them "
             "('above probes': its interval above every probe's). 'norm.': (score − random) / (oracle − random).", ""]
    checks = board.get("blind_check", {})
    if checks:
        lines += [f"Policies that read no observation, bound {board['blind_bound']:.0%} of the oracle–random range: "
                  + "; ".join(f"{c['task']} {c['agent']} {c['normalized']:.1%} ({'met' if c['met'] else 'MISSED'})"
                              for c in checks.values()), ""]
    lines += _aggregate_table(board)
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


def _ci(r: dict, name: str, digits: int = 1) -> str:
    return (f"{_fmt(r.get(name), digits)} [{_fmt(r.get(f'{name}_ci_low'), digits)}, "
            f"{_fmt(r.get(f'{name}_ci_high'), digits)}]")


def _aggregate_table(board: dict) -> list[str]:
    """rliable's aggregates over the tasks (normalized scores), per budget."""
    out = []
    for budget, agg in board.get("aggregate", {}).items():
        out += [f"Across tasks ({', '.join(agg['tasks'])}; budget {budget} steps; normalized score, random 0, "
                "oracle 1; rliable, 95 % stratified-bootstrap intervals over seeds):", "",
                "| agent | IQM | mean | median | optimality gap |", "|---|---|---|---|---|"]
        for agent, a in sorted(agg["agents"].items(), key=lambda kv: -(kv[1]["iqm"] or 0)):
            cells = [f"{_fmt(a[k])} [{_fmt(a[f'{k}_ci'][0])}, {_fmt(a[f'{k}_ci'][1])}]"
                     for k in ("iqm", "mean", "median", "optimality_gap")]
            out.append(f"| {agent} | " + " | ".join(cells) + " |")
        out.append("")
    return out


def _sample_efficiency(rows: list[dict], task: str, budgets: list[int]) -> list[str]:
    """Score [95 % CI over seeds] of each agent at each budget: how fast each learns."""
    out = ["Score by training budget (env steps):", "",
           "| agent | " + " | ".join(str(b) for b in budgets) + " |", "|---|" + "---|" * len(budgets)]
    for agent in dict.fromkeys(r["agent"] for r in rows if r["task"] == task):
        by_budget = {r["budget_steps"]: r for r in rows if r["task"] == task and r["agent"] == agent}
        cells = [_ci(by_budget[b], "score") if b in by_budget else "—" for b in budgets]
        out.append(f"| {agent} | " + " | ".join(cells) + " |")
    return out + [""]


def _p(r: dict, key: str) -> str:
    v = r.get(f"p_improve_{key}")
    return "—" if v is None else f"{v:.2f} [{r[f'p_improve_{key}_ci_low']:.2f}, {r[f'p_improve_{key}_ci_high']:.2f}]"


def _task_table(task_rows: list[dict]) -> list[str]:
    from baselines.registry import PROBES

    lines = ["| rank | agent | score [95 % CI] | norm. | time in band | settled | error outside band (rad/s) "
             "| time to settle (s) | effort Σa² | P(> ACPG) | P(> best probe) | above probes | failed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(task_rows, key=lambda r: (r["rank"] is None, r["rank"] or 0)):
        name = r["agent"] + (" †" if r["privileged"] else "") + (" ◇" if r["agent"] in PROBES else "")
        above = {True: "yes", False: "no", None: "—"}[r.get("above_probes")]
        lines.append(
            f"| {r['rank'] or '—'} | {name} | {_ci(r, 'score')} | {_fmt(r.get('normalized'))} | "
            f"{_fmt(r.get('time_in_band'))} | {_fmt(r.get('settled'))} | "
            f"{_fmt(r.get('error_outside_band_rad_s'), 3)} | "
            f"{_fmt(r.get('time_to_settle_s'))} | {_fmt(r.get('effort_activation'))} | {_p(r, 'acpg')} | "
            f"{_p(r, 'probe')} | {above} | {r['failed_cells']}/{r['cells']} |")
    best = next((r["best_probe"] for r in task_rows if r.get("best_probe")), None)
    if best is not None:
        beaters = [r["agent"] for r in task_rows if r.get("above_probes")]
        lines += ["", f"Best probe: {best}. Above every probe with 95 % intervals apart: "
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
