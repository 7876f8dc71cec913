"""What a board's numbers can be trusted for (issue 31): an edited cell whose digest was recomputed
is caught by recomputing it (``leaderboard --verify``), and a non-finite score is refused by name
instead of vanishing from a mean whose row still counts it."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from exo_hri_bench import leaderboard as lb
from exo_hri_bench.cli import main
from exo_hri_bench.leaderboard.cells import Cell, load_cell, with_digest

TINY = dict(tasks=["weak_muscle"], seeds=1, budget_steps=0, eval_episodes=1, workers=1,
            progress=False, plots=False)


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    out = tmp_path_factory.mktemp("board")
    lb.run_leaderboard(["acpg"], out_dir=out, **TINY)
    return out


def _cell_path(out):
    return next((out / "cells").glob("acpg__*.json"))


@pytest.mark.slow
def test_an_honest_board_verifies(board):
    res = lb.verify_board(board, 1)
    assert res["verified"] and res["counts"]["identical"] == 1


def test_an_edited_cell_with_a_recomputed_digest_is_caught_by_verify(board, tmp_path):
    import shutil

    out = tmp_path / "edited"
    shutil.copytree(board, out)
    path = _cell_path(out)
    cell = json.loads(path.read_text())
    cell["episodes"][0]["score"] += 0.7  # the edit, and a digest anyone can recompute
    path.write_text(json.dumps(with_digest({k: v for k, v in cell.items() if k != "content_digest"})))
    assert load_cell(path, Cell(**cell["cell"])) is not None  # the digest alone cannot tell
    res = CliRunner().invoke(main, ["leaderboard", "--verify", "1", "--out", str(out)])
    assert res.exit_code == 1 and "DIFFERENT" in res.output, res.output


@pytest.mark.parametrize("score", [float("nan"), float("inf"), -1.0, 250.0, "12", None])
def test_a_stored_cell_with_a_bad_score_is_refused_and_recomputed(board, tmp_path, score, caplog):
    import shutil

    out = tmp_path / "bad"
    shutil.copytree(board, out)
    path = _cell_path(out)
    cell = json.loads(path.read_text())
    cell["episodes"][0]["score"] = score
    body = {k: v for k, v in cell.items() if k != "content_digest"}
    path.write_text(json.dumps(with_digest(body)))
    assert load_cell(path, Cell(**cell["cell"])) is None
    assert "not numbers in [0, 100]" in caplog.text and not path.exists()


def test_aggregate_refuses_a_non_finite_score_by_cell():
    from exo_hri_bench.leaderboard.report import aggregate

    res = {"cell": {"agent": "acpg", "task": "weak_muscle", "budget_steps": 0}, "key": "acpg__x", "status": "ok",
           "error": None, "config_hash": "h", "episodes": [{"score": 50.0}, {"score": float("nan")}]}
    with pytest.raises(ValueError, match="acpg__x"):
        aggregate([res], ["acpg"], ["weak_muscle"])


def test_verify_names_a_malformed_cell_instead_of_crashing(board, tmp_path):
    import shutil

    out = tmp_path / "malformed"
    shutil.copytree(board, out)
    path = _cell_path(out)
    cell = json.loads(path.read_text())
    cell["episodes"] = ["not an episode"]
    path.write_text(json.dumps(cell))
    res = lb.verify_board(out, 1)
    assert not res["verified"] and res["counts"]["unreadable"] == 1
