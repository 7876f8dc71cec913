"""Checking a published board: recompute a sample of its cells and compare their scores.

A cell is a pure function of its configuration (same seed, same result, bit for bit, on the same
platform), so a cell whose recomputed episode scores differ from the stored ones was edited or was
computed by other code. This is how a board is checked; the cells' digests only catch accidents.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench.leaderboard.cells import Cell, bad_scores, run_cell


def verify_board(out_dir: str | Path, n: int, seed: int = 0, progress=None) -> dict[str, Any]:
    """Recompute ``n`` cells of the board in ``out_dir`` (chosen at random with ``seed``; all of them
    if it has fewer) and compare each episode's score with the stored one. Returns the counts and,
    per cell, the stored and recomputed mean scores and the largest difference."""
    folder = Path(out_dir) / "cells"
    paths = sorted(folder.glob("*.json")) if folder.is_dir() else []
    if not paths:
        raise ValueError(f"{out_dir}: no leaderboard cells to verify (expected {folder}/*.json)")
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"--verify takes a number of cells >= 1 (got {n!r})")
    chosen = np.random.default_rng(seed).choice(len(paths), size=min(n, len(paths)), replace=False)
    rows = []
    for i in sorted(int(k) for k in chosen):
        path = paths[i]
        try:
            stored = json.loads(path.read_text())
            cell = Cell(**stored["cell"])
        except (OSError, ValueError, TypeError, KeyError) as exc:
            rows.append({"cell": path.name, "verdict": "unreadable", "detail": f"{type(exc).__name__}: {exc}"})
            continue
        if progress is not None:
            progress(f"recomputing {cell.key}")
        if stored.get("config_hash") != cell.config_hash():
            rows.append({"cell": cell.key, "verdict": "other configuration",
                         "detail": "computed by another package, task or model version: not comparable"})
            continue
        episodes = stored.get("episodes")
        if not (isinstance(episodes, list) and all(isinstance(e, dict) for e in episodes)) or bad_scores(stored):
            rows.append({"cell": cell.key, "verdict": "unreadable", "detail": "episodes or scores malformed"})
            continue
        a = [e["score"] for e in episodes]
        b = [e["score"] for e in run_cell(cell)["episodes"]]
        same = a == b
        rows.append({"cell": cell.key, "verdict": "identical" if same else "DIFFERENT",
                     "stored_mean": float(np.mean(a)) if a else None,
                     "recomputed_mean": float(np.mean(b)) if b else None,
                     "max_difference": float(np.max(np.abs(np.subtract(a, b)))) if len(a) == len(b) and a else None})
    counts = {v: sum(r["verdict"] == v for r in rows) for v in ("identical", "DIFFERENT", "other configuration",
                                                                  "unreadable")}
    return {"checked": len(rows), "of": len(paths), "counts": counts, "cells": rows,
            "verified": counts["identical"] == len(rows)}
