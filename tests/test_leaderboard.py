"""Leaderboards: statistics on known data, resume, reproducibility across runs and backends, failed
cells, the template agent, and name errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.base import BaseAgent
from exo_hri_bench import leaderboard as lb
from exo_hri_bench.leaderboard import execution
from exo_hri_bench.leaderboard.report import markdown
from exo_hri_bench.stats import mean_ci

TINY = dict(tasks=["weak_muscle"], seeds=1, learner_seeds=1, budget_steps=0, eval_episodes=1, workers=1, progress=False)


class NaNAgent(BaseAgent):
    """Returns NaN actions: its cells must fail, cleanly."""

    name = "nan"

    def act(self, obs, info=None):
        return np.array([np.nan], np.float32)


def test_mean_ci_on_known_data():
    s = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    assert s["mean"] == 3.0 and s["n"] == 5 and s["ci_low"] < 3.0 < s["ci_high"]
    assert s == mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])  # seeded: same data, same interval
    rng = np.random.default_rng(0)
    x = rng.normal(10.0, 2.0, 400)
    s = mean_ci(x)
    half = 1.96 * 2.0 / np.sqrt(400)  # the normal-theory half width the bootstrap should approach
    assert s["ci_high"] - s["ci_low"] == pytest.approx(2 * half, rel=0.15)
    assert mean_ci([7.0]) == {"mean": 7.0, "ci_low": 7.0, "ci_high": 7.0, "n": 1}
    assert mean_ci([None, float("nan")])["mean"] is None
    assert mean_ci([1.0, None, 3.0])["n"] == 2


def test_score_definition():
    assert lb.episode_score([1.0, 2.0], 0.0) == 100.0
    assert lb.episode_score([None, None], 1e9) == pytest.approx(0.0)
    assert lb.episode_score([1.0, None], 0.5) == pytest.approx(100 * (0.25 + 0.5 * np.exp(-1)))


def test_tiny_leaderboard_resume_and_reproducibility(tmp_path, monkeypatch):
    board = lb.run_leaderboard(["acpg", "template"], out_dir=tmp_path / "a", **TINY)
    for name in ("leaderboard.md", "leaderboard.csv", "leaderboard.json", "index.html",
                 "omega_weak_muscle.png", "score_weak_muscle.png"):
        assert (tmp_path / "a" / name).stat().st_size > 0
    rows = {r["agent"]: r for r in board["rows"]}
    assert rows["acpg"]["failed_cells"] == 0 and rows["template"]["episodes"] == 1
    assert {"package_version", "git_commit", "mujoco_version", "task_versions", "seeds", "config_hash"} <= set(
        board["provenance"])
    # the same command again: identical numbers, and nothing recomputed
    calls = []
    real = lb.run_cell
    monkeypatch.setattr(execution, "run_cell", lambda c, *a: calls.append(c.key) or real(c, *a))
    again = lb.run_leaderboard(["acpg", "template"], out_dir=tmp_path / "a", **TINY)
    assert calls == [] and again["rows"] == board["rows"]
    # simulated interruption: one cell lost, one half-written; only those two are recomputed
    cells = tmp_path / "a" / "cells"
    (cells / "acpg__weak_muscle__b0__seed0.json").unlink()
    (cells / "template__weak_muscle__b0__seed0.json").write_text('{"key": "templ')
    resumed = lb.run_leaderboard(["acpg", "template"], out_dir=tmp_path / "a", **TINY)
    assert sorted(calls) == ["acpg__weak_muscle__b0__seed0", "template__weak_muscle__b0__seed0"]
    assert resumed["rows"] == board["rows"]
    # a fresh folder gives the same numbers bit for bit
    fresh = lb.run_leaderboard(["acpg", "template"], out_dir=tmp_path / "b", **TINY)
    assert fresh["rows"] == board["rows"]
    doc = json.loads((tmp_path / "b" / "leaderboard.json").read_text())
    assert doc["rows"][0]["agent"] == "acpg"


def test_a_failing_agent_is_a_failed_cell_and_the_rest_completes(tmp_path):
    board = lb.run_leaderboard(["acpg", f"{__name__}:NaNAgent"], out_dir=tmp_path, **TINY)
    rows = {r["agent"]: r for r in board["rows"]}
    bad = rows[f"{__name__}:NaNAgent"]
    assert bad["failed_cells"] == 1 and bad["score"] is None and "NaN" in bad["errors"][0]
    assert rows["acpg"]["failed_cells"] == 0 and rows["acpg"]["rank"] == 1


def test_unknown_names_list_the_valid_ones(tmp_path):
    with pytest.raises(ValueError, match="valid.*acpg"):
        lb.run_leaderboard(["acpgg"], out_dir=tmp_path, **TINY)
    with pytest.raises(ValueError, match="valid.*weak_muscle"):
        lb.run_leaderboard(["acpg"], out_dir=tmp_path, **{**TINY, "tasks": ["walking"]})
    with pytest.raises(ValueError, match="backend"):
        lb.run_leaderboard(["acpg"], out_dir=tmp_path, backend="slurm", **TINY)


def test_local_pool_and_ray_give_identical_numbers(tmp_path):
    pytest.importorskip("ray")
    kw = {**TINY, "workers": 2}
    agents = ["acpg", "td3"]
    local = lb.run_leaderboard(agents, out_dir=tmp_path / "local", **{**kw, "budget_steps": 100})
    ray_board = lb.run_leaderboard(agents, out_dir=tmp_path / "ray", backend="ray", **{**kw, "budget_steps": 100})
    assert ray_board["rows"] == local["rows"]
    assert all(r["failed_cells"] == 0 for r in local["rows"])


def test_learners_get_their_own_seed_count(tmp_path):
    board = lb.run_leaderboard(["acpg", "ppo"], out_dir=tmp_path, **{**TINY, "learner_seeds": 2, "plots": False})
    cells = {r["agent"]: r["cells"] for r in board["rows"]}
    assert cells == {"acpg": 1, "ppo": 2}


def test_a_physics_change_invalidates_stored_cells(monkeypatch):
    from exo_hri_bench.model import scene

    cell = lb.Cell(agent="acpg", task="weak_muscle", seed=0)
    before = cell.config_hash()
    original = scene.build_scene
    monkeypatch.setattr(scene, "build_scene", lambda cfg=None: original(scene.SceneConfig(integrator="implicitfast")))
    lb.model_digest.cache_clear()
    try:
        assert cell.config_hash() != before
    finally:
        monkeypatch.undo()
        lb.model_digest.cache_clear()
    assert cell.config_hash() == before


def test_the_board_says_who_beats_both_yardsticks():
    def cell(agent, scores):
        return {"cell": {"agent": agent, "task": "t"}, "status": "ok", "error": None, "config_hash": "h",
                "episodes": [{m: (s if m == "score" else 0.0) for m in lb.ROW_METRICS} for s in scores]}

    results = [cell("constant", [40.0, 42.0, 41.0]), cell("fixed_gain_score", [50.0, 51.0, 52.0]),
               cell("good", [80.0, 81.0, 82.0]), cell("close", [50.0, 60.0, 55.0]), cell("acpg", [10.0, 11.0, 9.0]),
               {**cell("oracle", [100.0, 100.0, 100.0]), "privileged": True}]
    rows = {r["agent"]: r for r in lb.aggregate(results, [c["cell"]["agent"] for c in results], ["t"])["rows"]}
    assert rows["good"]["beats_yardsticks"] is True
    assert rows["close"]["beats_yardsticks"] is False and rows["acpg"]["beats_yardsticks"] is False
    assert rows["constant"]["beats_yardsticks"] is None and rows["oracle"]["beats_yardsticks"] is None
    board = {"rows": list(rows.values()), "score": "s", "provenance": {
        "package_version": "x", "git_commit": "c" * 12, "mujoco_version": "m", "seeds": [0], "budget_steps": 0,
        "config_hash": "h", "task_versions": {"t": 0}}}
    assert "Beat both non-adaptive yardsticks (constant, fixed_gain_score; 95 % intervals apart): good" in \
        markdown(board)
    without = lb.aggregate(results[2:5], ["good", "close", "acpg"], ["t"])["rows"]
    assert all(r["beats_yardsticks"] is None for r in without)


def test_several_budgets_give_sample_efficiency_columns_and_plots(tmp_path):
    board = lb.run_leaderboard(["acpg", "constant"], ["weak_muscle"], 1, tmp_path, budget_steps=0, workers=1,
                               eval_episodes=1, progress=False, budgets=[600, 0])
    rows = {(r["agent"], r["budget_steps"]): r for r in board["rows"]}
    assert set(rows) == {("acpg", 0), ("acpg", 600), ("constant", 0), ("constant", 600)}
    assert rows[("acpg", 0)]["score"] == rows[("acpg", 600)]["score"]  # the ACPG does not learn
    assert {r["rank"] for r in board["rows"] if r["budget_steps"] == 0} == {1, 2}  # ranked per budget
    assert board["provenance"]["budgets"] == [0, 600]
    md = (tmp_path / "leaderboard.md").read_text()
    assert "Score by training budget" in md and "### budget 600 steps" in md and "budgets 0, 600 steps" in md
    assert (tmp_path / "budget_weak_muscle.png").stat().st_size > 5000
    assert len(list((tmp_path / "cells").glob("*.json"))) == 4


def test_the_paired_difference_sees_what_overlapping_intervals_hide():
    """Same held-out episodes: an agent 2 points above the ACPG on every one is above it (paired),
    though their unpaired intervals overlap; one that wins some and loses others is not; an agent
    whose episodes the ACPG never met has no pairs."""
    def cell(agent, scores, seeds=(11, 12, 13, 14)):
        return {"cell": {"agent": agent, "task": "t"}, "status": "ok", "error": None, "config_hash": "h",
                "episodes": [{**{m: 0.0 for m in lb.ROW_METRICS}, "score": s, "eval_seed": k, "user_index": None}
                             for s, k in zip(scores, seeds, strict=True)]}

    results = [cell("acpg", [10.0, 50.0, 90.0, 30.0]), cell("steady", [12.0, 52.0, 92.0, 32.0]),
               cell("mixed", [30.0, 30.0, 100.0, 20.0]), cell("elsewhere", [99.0, 99.0, 99.0, 99.0], (1, 2, 3, 4))]
    rows = {r["agent"]: r for r in lb.aggregate(results, ["acpg", "steady", "mixed", "elsewhere"], ["t"])["rows"]}
    assert rows["steady"]["score_ci_low"] < rows["acpg"]["score_ci_high"]  # unpaired: overlapping
    assert rows["steady"]["delta_acpg"] == pytest.approx(2.0) and rows["steady"]["delta_acpg_pairs"] == 4
    assert rows["steady"]["beats_acpg_paired"] is True and rows["steady"]["beats_acpg"] is False
    assert rows["elsewhere"]["beats_acpg"] is True and rows["acpg"]["beats_acpg"] is None  # 99s: apart
    assert rows["mixed"]["delta_acpg"] == pytest.approx(0.0) and rows["mixed"]["beats_acpg_paired"] is False
    assert rows["elsewhere"]["delta_acpg_pairs"] == 0 and rows["elsewhere"]["beats_acpg_paired"] is None
    assert rows["acpg"]["delta_acpg"] is None
    board = {"rows": list(rows.values()), "score": "s", "provenance": {
        "package_version": "x", "git_commit": "c" * 12, "mujoco_version": "m", "seeds": [0], "budget_steps": 0,
        "config_hash": "h", "task_versions": {"t": 0}}}
    text = markdown(board)
    assert "+2.0 [+2.0, +2.0] (4)" in text
    assert "paired 95 % interval of the difference above 0): steady" in text
    assert "Above the ACPG with 95 % intervals apart: elsewhere\n" in text
    rows["mixed"].update(delta_acpg=-0.04, delta_acpg_ci_low=-12.34, delta_acpg_ci_high=0.04)
    assert "+0.0 [-12.3, +0.0] (4)" in markdown(board)  # a difference that rounds to 0 is never "-0.0"


def test_cohort_cells_meet_every_held_out_user_equally_often():
    """Ten episodes over eight held-out users are two rounds (16 runs), each user twice, and the first
    round is the one-pass evaluation (same seeds, users in order); the seeds are all different."""
    from exo_hri_bench.leaderboard.cells import _eval_seeds

    runs = lb.cohort_runs("cohort", 3, 8, 10)
    users = [options["user_index"] for _, options in runs]
    assert len(runs) == 16 and all(users.count(u) == 2 for u in range(8))
    assert [s for s, _ in runs[:8]] == _eval_seeds("cohort", 3, 8) and users[:8] == list(range(8))
    assert len({s for s, _ in runs}) == 16
    assert len(lb.cohort_runs("cohort", 3, 8, 1)) == 8  # never fewer than one round


def test_the_command_line_defaults_are_the_library_defaults():
    from exo_hri_bench.cli import leaderboard_cmd

    defaults = {p.name: p.default for p in leaderboard_cmd.params}
    assert defaults["seeds"] == lb.SEEDS and defaults["learner_seeds"] == lb.LEARNER_SEEDS
    assert defaults["eval_episodes"] == lb.EVAL_EPISODES and defaults["budget_steps"] == lb.DEFAULT_BUDGET
