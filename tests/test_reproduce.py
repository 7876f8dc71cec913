"""The reproduce command: a smoke run (a few training steps, 2 trials) writes the documented schema."""

import json
import sys

import pytest
from click.testing import CliRunner

from exo_hri_bench.cli import main


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["weak", "strong"])
def test_reproduce_smoke_writes_results_schema(tmp_path, scenario):
    out = tmp_path / scenario
    res = CliRunner().invoke(
        main, ["reproduce", "--scenario", scenario, "--out", str(out), "--trials", "2", "--seed", "3",
               "--train-steps", "80", "--td3-seeds", "2", "--no-progress"],
    )
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    assert data["scenario"] == scenario and data["seed"] == 3 and data["package_version"]
    for method in ("acpg", "fixed_gain", "td3"):
        r = data[method]
        assert len(r["time_to_band_s"]) == 2 and all(len(seg) == 3 for seg in r["time_to_band_s"])
        assert all(v is None or 0 <= v <= 10 for seg in r["time_to_band_s"] for v in seg)
        assert len(r["steady_iae"]) == 2 and all(v >= 0 for v in r["steady_iae"])
        assert len(r["amplification"]) == 2
    assert isinstance(data["iae_reduction"], float) and isinstance(data["iae_reduction_fixed_gain"], float)
    # TD3 over 2 training seeds (the run's seed first): each kept, the first is "td3", and the median
    assert list(data["td3_seeds"]) == ["3", "4"] and data["td3_seeds"]["3"] == data["td3"]
    assert data["td3_seeds_summary"]["3"]["iae_reduction"] == pytest.approx(data["iae_reduction"])
    iaes = [data["td3_seeds_summary"][s]["median_steady_iae"] for s in ("3", "4")]
    assert data["td3_median_over_seeds"]["median_steady_iae"] == pytest.approx(sum(iaes) / 2)
    assert data["td3_median_over_seeds"]["seeds"] == [3, 4] and "td3 seed    4" in res.output
    assert data["fixed_gain"]["gain"] > 0 and len(data["fixed_gain"]["tuning_returns"]) > 5
    assert (out / "energy.png").stat().st_size > 10_000 and (out / "frequency.png").stat().st_size > 10_000
    assert "iae_reduction" in res.output
    # the result leads: TD3's median over seeds and the claim's verdict, before the table
    first, second = res.output.strip().splitlines()[:2]
    assert first.startswith("RESULT") and "median over 2 training seeds" in first
    red = data["td3_median_over_seeds"]["median_iae_reduction"]
    assert f"iae_reduction {red:.3f}" in first
    assert second.startswith("the paper's claim") and second.split(": ")[-1] in ("MET", "MISSED")
    assert "amp = median E_eff / E" in res.output
    if scenario == "weak":  # the ACPG can never reach the band for the weak user
        assert all(v is None for seg in data["acpg"]["time_to_band_s"] for v in seg)


@pytest.mark.slow
def test_reproduce_is_deterministic(tmp_path):
    args = ["reproduce", "--scenario", "strong", "--trials", "1", "--train-steps", "70", "--no-progress", "--no-plots"]
    runs = []
    for k in range(2):
        out = tmp_path / str(k)
        assert CliRunner().invoke(main, [*args, "--out", str(out)]).exit_code == 0
        d = json.loads((out / "results.json").read_text())
        runs.append((d["td3"], d["acpg"]))
    assert runs[0] == runs[1]


def _tiny_reproduce(out, scenario: str, *options: str):
    """A one-trial reproduction with 40 training steps; its CLI output and results.json."""
    res = CliRunner().invoke(main, ["reproduce", "--scenario", scenario, "--trials", "1", "--train-steps", "40",
                                    *options, "--out", str(out), "--no-progress", "--no-plots"])
    assert res.exit_code == 0, res.output
    return res, json.loads((out / "results.json").read_text())


@pytest.mark.slow
def test_reproduce_trains_the_listed_seeds(tmp_path):
    """--seed-list names the training seeds (the first is the one reported as td3); trials still
    derive from --seed, so they match a run with the default seeds."""
    _, d = _tiny_reproduce(tmp_path / "r", "weak", "--seed-list", "3,4")
    assert sorted(d["td3_seeds"]) == ["3", "4"] and d["td3"] == d["td3_seeds"]["3"]
    res = CliRunner().invoke(main, ["reproduce", "--scenario", "weak", "--seed-list", "3,x", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--seed-list" in res.output


@pytest.mark.slow
def test_reproduce_can_train_the_residual_learner(tmp_path):
    """--residual-j trains TD3 as the leaderboard's learners: before a gradient step it is the ACPG."""
    res, d = _tiny_reproduce(tmp_path / "r", "strong", "--td3-seeds", "1", "--residual-j", "25")
    assert d["td3_residual_j"] == 25.0 and "at most 25 J around the ACPG" in res.output
    assert d["td3"]["steady_iae"] == d["acpg"]["steady_iae"]  # 40 steps < learning_starts: no update yet


def test_import_is_light_and_silent():
    import subprocess

    # (how long the import takes is measured by a command, not a test: see docs/performance.md)
    code = "import sys, exo_hri_bench; print('torch' in sys.modules, 'stable_baselines3' in sys.modules, " \
           "'mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stderr == ""
    assert out.stdout.split() == ["False", "False", "False"]


def test_assets_and_tasks_ship_as_package_data():
    from importlib import resources

    assert resources.files("exo_hri_bench.tasks").joinpath("paper", "weak.json").is_file()


@pytest.mark.slow
def test_reproduce_trains_other_learners_beside_td3(tmp_path):
    """--also sac,ppo: the same seeds and budget; each seed's summary and the median kept."""
    out = tmp_path / "r"
    res, d = _tiny_reproduce(out, "weak", "--td3-seeds", "2", "--also", "sac,ppo")
    assert set(d["learners"]) == {"sac", "ppo"} and set(d["learners"]["ppo"]["seeds"]) == {"10", "11"}
    assert d["learners"]["sac"]["median_over_seeds"]["seeds"] == [10, 11]
    assert all(len(r["steady_iae"]) == 1 for r in d["learners"]["sac"]["seeds"].values())
    assert "ppo (acting as td3) median over 2 seeds" in res.output
    bad = CliRunner().invoke(main, ["reproduce", "--scenario", "weak", "--out", str(out), "--also", "sac,sac"])
    assert bad.exit_code == 2 and "each once" in bad.output


@pytest.mark.slow
def test_other_learners_act_as_td3_does(tmp_path):
    """--also learners take TD3's action: E_eff itself by default, the residual with --residual-j. At
    40 steps SAC has not updated (learning_starts 100): as a residual it is the ACPG exactly, acting on
    E_eff it is not."""
    _, own = _tiny_reproduce(tmp_path / "e", "strong", "--td3-seeds", "1", "--also", "sac")
    _, res = _tiny_reproduce(tmp_path / "r", "strong", "--td3-seeds", "1", "--also", "sac", "--residual-j", "25")
    assert res["learners"]["sac"]["seeds"]["10"]["steady_iae"] == res["acpg"]["steady_iae"]
    assert own["learners"]["sac"]["seeds"]["10"]["steady_iae"] != own["acpg"]["steady_iae"]
