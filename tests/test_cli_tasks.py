"""CLI contracts of ``rollout``, ``bench env`` and ``leaderboard``."""

from __future__ import annotations

import csv
import json

import pytest
from click.testing import CliRunner

from exo_hri_bench.cli import main


@pytest.mark.slow
def test_rollout_writes_series_metrics_plots(tmp_path):
    out = tmp_path / "ro"
    res = CliRunner().invoke(main, ["rollout", "--task", "cohort", "--agent", "acpg", "--user", "2", "--out",
                                    str(out), "--no-video"])
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())
    duration = sum(m["segment_s"])  # cohort draws its segments' lengths per episode
    assert m["task"] == "cohort" and m["agent"] == "acpg" and m["steps"] == round(duration / 0.1)
    assert len(m["time_to_band_s"]) == 3 and "user_effort_activation" in m and m["physics_error"] is None
    assert 0.0 <= m["wearer"]["score"] <= 100.0 and 0.03 <= m["user"]["band_rad_s"] <= 0.08
    with open(out / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == round(duration * 200)
    assert {"t", "omega", "omega_desired", "exo_q_0", "tau_hri_est_3"} <= set(rows[0])
    for name in ("omega.png", "energy.png", "joints.png"):
        assert (out / name).stat().st_size > 1000
    bad = CliRunner().invoke(main, ["rollout", "--task", "weak_muscle", "--agent", "nope", "--out", str(out)])
    assert bad.exit_code == 2 and "valid" in bad.output


@pytest.mark.slow
def test_bench_env_prints_the_contract_keys():
    res = CliRunner().invoke(main, ["bench", "env", "--task", "strong_muscle", "--episodes", "1", "--steps", "20",
                                    "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["realtime_factor"] > 0 and d["ratio_to_raw_physics"] > 1.0  # the env does more than mj_step
    assert d["simulated_s_per_episode"] == 2.0
    # the machine yardstick: the env's wall time per 5 ms physics step (20 per agent step) in walker steps
    assert d["walker_mj_step_us"] > 0
    assert d["cost_in_walker_steps"] * d["walker_mj_step_us"] == pytest.approx(1e3 * d["env_step_ms"] / 20, rel=1e-9)
    ref = CliRunner().invoke(main, ["bench", "env", "--task", "strong_muscle", "--episodes", "3", "--steps", "5",
                                    "--json"])
    assert ref.exit_code == 0, ref.output
    r = json.loads(ref.output)
    assert r["ratio_to_raw_physics"] > 1.0
    # the ratio is paired per episode: the median of the three episodes' own ratios
    assert len(r["ratio_per_episode"]) == 3 and r["ratio_to_raw_physics"] == sorted(r["ratio_per_episode"])[1]


def test_bench_env_breakdown_accounts_for_the_period():
    """Every clocked part is non-negative (no call is counted twice or outside the period) and they
    add up to the period."""
    res = CliRunner().invoke(main, ["bench", "env", "--task", "strong_muscle", "--breakdown", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    parts = d["parts_us"]
    assert d["agent_periods"] == 300 and parts["mj_step"] > 0
    assert all(v >= 0 for v in parts.values()), parts
    assert sum(parts.values()) == pytest.approx(d["us_per_period"], rel=1e-9)


@pytest.mark.slow
def test_leaderboard_cli_and_its_errors(tmp_path):
    res = CliRunner().invoke(main, ["leaderboard", "--agents", "acpg,random", "--tasks", "strong_muscle",
                                    "--seeds", "1", "--budget", "0", "--eval-episodes", "1", "--workers", "1",
                                    "--out", str(tmp_path), "--no-progress", "--no-plots"])
    assert res.exit_code == 0, res.output
    assert "strong_muscle" in res.output and (tmp_path / "leaderboard.md").exists()
    bad = CliRunner().invoke(main, ["leaderboard", "--agents", "acpg", "--tasks", "swim", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "valid" in bad.output


def test_bench_behaviour_reports_per_episode_segments():
    res = CliRunner().invoke(main, ["bench", "behaviour", "--task", "weak_muscle", "--episodes", "1", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    ep = d["episodes"][0]
    assert len(ep["time_to_band_s"]) == len(ep["overshoot_rad_s"]) == len(ep["band_exits"]) == 3
    assert ep["schedule_rad_s"] == [1.7, 2.0, 1.8] and all(v >= 0 for v in ep["overshoot_rad_s"])


def test_push_energy_has_the_sign_of_the_push():
    from exo_hri_bench.perf.env import push_energy

    res = push_energy("strong_muscle", duration_s=2.0)
    for sensors in ("realistic", "noise_free"):
        assist, resist = res["runs"][f"{sensors}/assist"], res["runs"][f"{sensors}/resist"]
        assert assist["pulses"] >= 3 and resist["pulses"] >= 3
        assert assist["energy_true_j"] > 0 > resist["energy_true_j"]
        assert assist["muscle_abs_work_j"] > 0 and resist["muscle_abs_work_j"] > 0
    # the ground truth does not depend on the sensors; the estimate does
    assert res["runs"]["realistic/assist"]["energy_true_j"] == res["runs"]["noise_free/assist"]["energy_true_j"]
