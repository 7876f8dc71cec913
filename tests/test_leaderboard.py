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

TINY = dict(tasks=["weak_muscle"], seeds=1, budget_steps=0, eval_episodes=1, workers=1, progress=False)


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


def test_the_paper_score_is_kept_for_the_reproduction():
    from exo_hri_bench.icpg.metrics import paper_score

    assert paper_score([1.0, 2.0], 0.0) == 100.0
    assert paper_score([None, None], 1e9) == pytest.approx(0.0)
    assert paper_score([1.0, None], 0.5) == pytest.approx(100 * (0.25 + 0.5 * np.exp(-1)))


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_local_pool_and_ray_give_identical_numbers(tmp_path):
    pytest.importorskip("ray")
    kw = {**TINY, "workers": 2}
    agents = ["acpg", "td3"]
    local = lb.run_leaderboard(agents, out_dir=tmp_path / "local", **{**kw, "budget_steps": 100})
    ray_board = lb.run_leaderboard(agents, out_dir=tmp_path / "ray", backend="ray", **{**kw, "budget_steps": 100})
    assert ray_board["rows"] == local["rows"]
    assert all(r["failed_cells"] == 0 for r in local["rows"])


@pytest.mark.slow
def test_seeds_are_a_count_or_a_list(tmp_path):
    board = lb.run_leaderboard(["acpg"], out_dir=tmp_path, **{**TINY, "seeds": [7, 3], "plots": False})
    assert board["provenance"]["seeds"] == [7, 3] and board["rows"][0]["seeds"] == [3, 7]
    assert sorted(p.name for p in (tmp_path / "cells").glob("*.json")) == [
        "acpg__weak_muscle__b0__seed3.json", "acpg__weak_muscle__b0__seed7.json"]
    for bad in ([], [1, 1], [-1], [True]):
        with pytest.raises(ValueError, match="seeds"):
            lb.run_leaderboard(["acpg"], out_dir=tmp_path, **{**TINY, "seeds": bad})


def test_a_physics_change_invalidates_stored_cells(monkeypatch):
    from exo_hri_bench import provenance
    from exo_hri_bench.model import scene

    cell = lb.Cell(agent="acpg", task="weak_muscle", seed=0)
    before = cell.config_hash()
    original = scene.build_scene
    monkeypatch.setattr(scene, "build_scene", lambda cfg=None: original(scene.SceneConfig(integrator="implicitfast")))
    provenance.model_digest.cache_clear()
    try:
        assert cell.config_hash() != before
    finally:
        monkeypatch.undo()
        provenance.model_digest.cache_clear()
    assert cell.config_hash() == before


def _cell(agent, per_seed, task="t", users=(None,), privileged=False):
    """Hand-made cells of one agent: per seed, a list of episode scores (each met by every user)."""
    out = []
    for seed, scores in enumerate(per_seed):
        eps = [{**{m: 0.0 for m in lb.ROW_METRICS}, "score": s, "user_index": u, "eval_seed": 100 * seed + i}
               for i, s in enumerate(scores) for u in users]
        out.append({"cell": {"agent": agent, "task": task, "seed": seed}, "status": "ok", "error": None,
                    "config_hash": "h", "episodes": eps, "privileged": privileged})
    return out


def _board(rows):
    return {"rows": rows, "score": "s", "blind_bound": 0.1, "blind_check": {}, "aggregate": {}, "provenance": {
        "package_version": "x", "git_commit": "c" * 12, "mujoco_version": "m", "seeds": [0, 1, 2], "budget_steps": 0,
        "config_hash": "h", "task_versions": {"t": 0}}}


@pytest.mark.slow
def test_the_board_says_who_clears_every_probe():
    from baselines.registry import PROBES

    seeds = 4
    base = {"open_loop": 40.0, "affine": 40.5, "offset": 41.0, "constant": 42.0, "fixed_gain_score": 43.0,
            "random": 5.0}
    assert set(base) == set(PROBES)
    probes = [c for p in PROBES for c in _cell(p, [[base[p] + s] * 3 for s in range(seeds)])]
    results = probes + _cell("good", [[80.0 + s] * 3 for s in range(seeds)]) + \
        _cell("close", [[30.0 + 10 * s] * 3 for s in range(seeds)]) + \
        _cell("oracle", [[100.0] * 3] * seeds, privileged=True)
    agents = list(dict.fromkeys(c["cell"]["agent"] for c in results))
    board = lb.aggregate(results, agents, ["t"])
    rows = {r["agent"]: r for r in board["rows"]}
    assert rows["good"]["above_probes"] is True and rows["close"]["above_probes"] is False
    assert rows["constant"]["above_probes"] is None and rows["oracle"]["above_probes"] is None
    assert rows["good"]["best_probe"] == "fixed_gain_score"  # the highest-scoring probe
    assert rows["good"]["p_improve_probe"] == 1.0 and rows["close"]["p_improve_probe"] < 1.0
    assert rows["random"]["normalized"] == 0.0 and rows["oracle"]["normalized"] == 1.0
    # open_loop, constant and random read no observation: the bound is checked on the best of them
    check = board["blind_check"][f"t@{lb.DEFAULT_BUDGET}"]
    assert check["agent"] == "constant" and check["met"] is False  # (43.5 − 6.5) / (100 − 6.5) ≫ 10 %
    assert check["normalized"] == pytest.approx((43.5 - 6.5) / (100 - 6.5))
    assert "Above every probe with 95 % intervals apart: good" in markdown({**_board(board["rows"]),
                                                                              "blind_check": board["blind_check"]})
    without = lb.aggregate([c for c in results if c["cell"]["agent"] != "offset"],
                           [a for a in agents if a != "offset"], ["t"])["rows"]
    assert all(r["above_probes"] is None for r in without)


def test_intervals_are_over_training_seeds_not_episodes():
    """Two agents of the same mean: one whose seeds agree, one whose episodes agree within a seed but
    whose seeds disagree. Resampling episodes would call the second precise; over seeds its interval
    is wide, and the first's narrow. The interval is the same on every call (seeded)."""
    steady = _cell("steady", [[50.0 + d for d in (-20.0, 0.0, 20.0)] * 10 for _ in range(10)])
    luck = _cell("luck", [[s] * 30 for s in (10.0, 90.0) * 5])
    rows = {r["agent"]: r for r in lb.aggregate(steady + luck, ["steady", "luck"], ["t"])["rows"]}
    assert rows["steady"]["score"] == pytest.approx(50.0) and rows["luck"]["score"] == pytest.approx(50.0)
    assert rows["steady"]["score_ci_high"] - rows["steady"]["score_ci_low"] < 1e-9  # every seed means 50
    assert rows["luck"]["score_ci_high"] - rows["luck"]["score_ci_low"] > 30.0
    assert rows["luck"]["score_per_seed"] == [10.0, 90.0] * 5
    again = {r["agent"]: r for r in lb.aggregate(steady + luck, ["steady", "luck"], ["t"])["rows"]}
    assert again["luck"]["score_ci_low"] == rows["luck"]["score_ci_low"]


def test_held_out_users_are_strata_of_the_bootstrap():
    """Every seed's score is its mean over the users; users are not resampled: an agent whose seeds
    agree on every user has a zero-width interval, however different the users are."""
    users = (0, 1, 2)
    cells = _cell("a", [[10.0] for _ in range(6)], users=users)
    for c in cells:  # user 0 scores 10, user 1 scores 50, user 2 scores 90, on every seed
        for e in c["episodes"]:
            e["score"] = 10.0 + 40.0 * e["user_index"]
    row = lb.aggregate(cells, ["a"], ["t"])["rows"][0]
    assert row["score"] == pytest.approx(50.0) and row["score_ci_low"] == row["score_ci_high"] == row["score"]


@pytest.mark.slow
def test_several_budgets_give_sample_efficiency_columns_and_plots(tmp_path):
    board = lb.run_leaderboard(["acpg", "offset"], ["weak_muscle"], 1, tmp_path, budget_steps=0, workers=1,
                               eval_episodes=1, progress=False, budgets=[600, 0])
    rows = {(r["agent"], r["budget_steps"]): r for r in board["rows"]}
    assert set(rows) == {("acpg", 0), ("acpg", 600), ("offset", 0), ("offset", 600)}
    assert rows[("acpg", 0)]["score"] == rows[("acpg", 600)]["score"]  # the ACPG does not learn
    assert {r["rank"] for r in board["rows"] if r["budget_steps"] == 0} == {1, 2}  # ranked per budget
    assert board["provenance"]["budgets"] == [0, 600]
    md = (tmp_path / "leaderboard.md").read_text()
    assert "Score by training budget" in md and "### budget 600 steps" in md and "budgets 0, 600 steps" in md
    assert (tmp_path / "budget_weak_muscle.png").stat().st_size > 5000
    assert len(list((tmp_path / "cells").glob("*.json"))) == 4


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


@pytest.mark.slow
def test_the_seed_options_make_the_seed_list(tmp_path):
    from click.testing import CliRunner

    from exo_hri_bench.cli import main
    from exo_hri_bench.cli_types import training_seeds

    assert training_seeds(3, 100, None) == [100, 101, 102] and training_seeds(3, 0, [5, 9]) == [5, 9]
    res = CliRunner().invoke(main, ["leaderboard", "--agents", "acpg", "--tasks", "weak_muscle", "--seed-list", "4,4",
                                    "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--seed-list" in res.output and "distinct" in res.output
    res = CliRunner().invoke(main, ["leaderboard", "--agents", "acpg", "--tasks", "weak_muscle", "--seeds", "2",
                                    "--seed-offset", "7", "--budget", "0", "--eval-episodes", "1", "--no-progress",
                                    "--no-plots", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "cells").glob("*.json")) == [
        "acpg__weak_muscle__b0__seed7.json", "acpg__weak_muscle__b0__seed8.json"]


def test_the_command_line_defaults_are_the_library_defaults():
    from exo_hri_bench.cli import leaderboard_cmd

    defaults = {p.name: p.default for p in leaderboard_cmd.params}
    assert defaults["seeds"] == lb.SEEDS == 10 and defaults["seed_offset"] == 0 and defaults["seed_list"] is None
    assert defaults["eval_episodes"] == lb.EVAL_EPISODES and defaults["budget_steps"] == lb.DEFAULT_BUDGET


@pytest.mark.slow
def test_intervals_are_the_same_in_every_process_and_leave_numpys_generator_alone():
    """rliable's bootstrap draws from numpy's global generator whatever its random_state says: the
    interval must still be a function of the data (here in a fresh interpreter too), and the caller's
    generator state must come back untouched."""
    import subprocess
    import sys

    from exo_hri_bench.leaderboard import intervals

    m = np.arange(30.0).reshape(10, 3) ** 1.3
    np.random.seed(5)  # noqa: NPY002  (the legacy global generator is the one at stake)
    expected_next = np.random.rand()  # noqa: NPY002
    np.random.seed(5)  # noqa: NPY002
    here = intervals.estimate(m)
    assert np.random.rand() == expected_next and intervals.estimate(m) == here  # noqa: NPY002
    code = ("import numpy as np; from exo_hri_bench.leaderboard import intervals; "
            "print(repr(intervals.estimate(np.arange(30.0).reshape(10, 3) ** 1.3)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.strip() == repr(here)
