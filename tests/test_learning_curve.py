"""The reduced env's learning curve: medians with intervals over seeds, the paper's claims, the CLI."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from exo_hri_bench.cli import main
from exo_hri_bench.icpg.metrics import paper_score
from exo_hri_bench.learning_curve import curve_of, format_curve, meets_claim, parse_budgets
from exo_hri_bench.reproduce import STRONG_CLAIM_IAE_REDUCTION
from exo_hri_bench.stats import median_ci


def test_median_ci_counts_never_as_largest():
    assert median_ci([1.0, 2.0, 3.0, 4.0, 5.0])["median"] == 3.0
    s = median_ci([3.0, 1.0, None, 2.0, None])  # sorted: 1, 2, 3, never, never
    assert s["median"] == 3.0 and s["ci_high"] is None and s["ci_low"] == 1.0 and s["n"] == 5
    assert median_ci([1.0, None, None])["median"] is None
    assert median_ci([1.0, 2.0, None, None])["median"] is None  # np.median's mean of 2 and never: never
    assert median_ci([None])["median"] is None and median_ci([0.5]) == {"median": 0.5, "ci_low": 0.5,
                                                                       "ci_high": 0.5, "n": 1}
    x = [0.3, -1.2, 0.8, 0.1, 0.45]
    s = median_ci(x)
    assert s == median_ci(x)  # seeded
    assert min(x) <= s["ci_low"] <= s["median"] <= s["ci_high"] <= max(x) and s["ci_low"] < s["ci_high"]
    assert median_ci([1.0, float("nan")])["median"] is None


def _rec(iaes, times):
    return {"steady_iae": list(iaes), "time_to_band_s": [list(t) for t in times], "amplification": [1.0] * len(iaes)}


def _point(red, times):
    return {"iae_reduction": {"median": red}, "time_to_band_s": [{"median": t} for t in times]}


def test_meets_claim_per_scenario():
    acpg = {"time_to_band_s": [{"median": None}, {"median": 2.0}, {"median": None}]}  # reaches segment 2 alone
    assert meets_claim("weak", _point(0.1, [4.9, None, 0.0]), acpg) is True  # segment 2 is not the claim's
    assert meets_claim("weak", _point(0.9, [5.0, 1.0, 1.0]), acpg) is False  # "less than five seconds"
    assert meets_claim("weak", _point(0.9, [1.0, 1.0, None]), acpg) is False
    assert meets_claim("weak", _point(0.9, [1.0, 1.0, 1.0]), {"time_to_band_s": [{"median": 1.0}] * 3}) is None
    assert meets_claim("strong", _point(STRONG_CLAIM_IAE_REDUCTION, [None] * 3), acpg) is True
    assert meets_claim("strong", _point(0.649, [1.0] * 3), acpg) is False
    assert meets_claim("strong", _point(None, [1.0] * 3), acpg) is False


def test_curve_of_reduces_per_seed_then_over_seeds():
    never = [None, None, None]
    acpg = _rec([2.0, 2.0, 4.0], [never] * 3)  # median IAE 2.0
    seeds = {"10": _rec([1.0, 1.0, 1.0], [[1.0, 2.0, 3.0]] * 3),  # reduction 0.5
             "11": _rec([3.0, 3.0, 3.0], [never] * 3),  # -0.5
             "12": _rec([0.4, 0.5, 0.6], [[0.5, 9.0, 1.0], [0.7, None, 1.0], [0.6, 9.0, 1.0]])}  # 0.75
    run = {"acpg": acpg, "fixed_gain": {**_rec([0.5] * 3, [[1.0, 1.0, 1.0]] * 3), "gain": 35.5},
           "td3_seeds": seeds, "trials": 3, "trial_seeds": [1, 2, 3], "package_version": "x",
           "action_mode": "energy", "td3_residual_j": None,
           "learners": {"ppo": {"seeds": {"10": acpg, "11": acpg, "12": acpg}}}}
    curve = curve_of("weak", {5: run, 20: run})
    p = curve["learners"]["td3"]["5"]
    assert [p["seeds"][s]["iae_reduction"] for s in ("10", "11", "12")] == pytest.approx([0.5, -0.5, 0.75])
    assert p["iae_reduction"]["median"] == pytest.approx(0.5) and p["iae_reduction"]["n"] == 3
    assert p["seeds"]["12"]["time_to_band_s"] == [0.6, 9.0, 1.0]
    # per segment over seeds (never sorts last): (1.0, never, 0.6), (2.0, never, 9.0), (3.0, never, 1.0)
    assert [seg["median"] for seg in p["time_to_band_s"]] == pytest.approx([1.0, 9.0, 3.0])
    assert all(seg["ci_high"] is None for seg in p["time_to_band_s"])
    want = np.mean([np.mean([paper_score(t, i) for t, i in zip(r["time_to_band_s"], r["steady_iae"], strict=True)])
                    for r in seeds.values()])
    assert p["score"]["mean"] == pytest.approx(want)
    assert p["meets_claim"] is False  # the middle segment in 9 s, not under 5
    assert curve["learners"]["ppo"]["20"]["iae_reduction"]["median"] == 0.0
    assert curve["acpg"]["iae_reduction"] == 0.0 and curve["fixed_gain"]["iae_reduction"] == pytest.approx(0.75)
    assert curve["budgets_episodes"] == [5, 20] and curve["training_seeds"] == [10, 11, 12]
    text = format_curve(curve)
    assert "weak, 3 training seeds x 3 test trials" in text
    assert "td3                 5  0.500" in text and "claim MISSED" in text and "(gain 35.5)" in text


def test_parse_budgets_refuses_bad_lists():
    assert parse_budgets("100,5,20") == [5, 20, 100] and parse_budgets("5") == [5]
    for bad in ("5,5", "0", "5,x", "", "10001"):
        with pytest.raises(ValueError, match="training budgets"):
            parse_budgets(bad)


@pytest.mark.slow
def test_reproduce_at_several_budgets_writes_the_curve(tmp_path):
    out = tmp_path / "curve"
    res = CliRunner().invoke(main, ["reproduce", "--scenario", "strong", "--out", str(out), "--trials", "2",
                                    "--train-episodes", "2,1", "--td3-seeds", "2", "--no-progress", "--no-plots"])
    assert res.exit_code == 0, res.output
    curve = json.loads((out / "curve.json").read_text())
    assert curve["budgets_episodes"] == [1, 2] and curve["claim"] == "median iae_reduction >= 0.65"
    for n in (1, 2):
        run = json.loads((out / f"episodes_{n}" / "results.json").read_text())
        assert run["train_steps"] == 300 * n
        point = curve["learners"]["td3"][str(n)]
        assert {s: v["iae_reduction"] for s, v in point["seeds"].items()} == pytest.approx(
            {s: v["iae_reduction"] for s, v in run["td3_seeds_summary"].items()})
        assert point["iae_reduction"]["median"] == pytest.approx(run["td3_median_over_seeds"]["median_iae_reduction"])
    assert "learning curve: strong, 2 training seeds x 2 test trials" in res.output


@pytest.mark.parametrize("args, message", [
    (["--train-episodes", "5,5"], "distinct"),
    (["--train-episodes", "five"], "whole numbers"),
    (["--train-episodes", "5,20", "--train-steps", "100"], "--train-steps sets one budget"),
])
def test_reproduce_refuses_bad_budgets(tmp_path, args, message):
    res = CliRunner().invoke(main, ["reproduce", "--scenario", "weak", "--out", str(tmp_path / "x"), *args])
    assert res.exit_code != 0 and message in res.output and not (tmp_path / "x" / "curve.json").exists()
