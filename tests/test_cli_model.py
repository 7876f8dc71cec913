"""CLI contracts of ``model info``, ``bench physics`` and ``model render``."""

import json

from click.testing import CliRunner

from exo_hri_bench.cli import main


def test_model_info_json_contract():
    res = CliRunner().invoke(main, ["model", "info", "--height", "1.8", "--mass", "80", "--sex", "male",
                                    "--strength", "0.6", "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.output)
    for key in ("nq", "nv", "nu", "n_muscles", "muscles", "exo_mass_kg", "human_mass_kg",
                "max_isometric_torque_nm", "exo_torque_limit_nm"):
        assert key in info
    assert info["n_muscles"] == 18 == len(info["muscles"])
    assert abs(info["human_mass_kg"] - 80.0) < 1e-9
    assert set(info["max_isometric_torque_nm"]) == {"hip_flexion", "hip_extension", "knee_flexion",
                                                     "knee_extension", "ankle_plantarflexion", "ankle_dorsiflexion"}
    full = json.loads(CliRunner().invoke(main, ["model", "info", "--height", "1.8", "--mass", "80", "--json"]).output)
    weak, strong = info["max_isometric_torque_nm"], full["max_isometric_torque_nm"]
    ratio = weak["ankle_dorsiflexion"] / strong["ankle_dorsiflexion"]
    assert 0.55 < ratio < 0.65  # active scales by 0.6; passive force at neutral is tiny


def test_model_info_with_orthoses():
    info = json.loads(CliRunner().invoke(main, ["model", "info", "--afo", "--json"]).output)
    assert "left_foot" in info["cuffs"] and info["nv"] == 19 and 12.0 < info["exo_mass_kg"] < 13.0


def test_model_info_rejects_bad_users_with_a_clear_error():
    res = CliRunner().invoke(main, ["model", "info", "--height", "2.5", "--json"])
    assert res.exit_code == 2 and "'--height'" in res.output and "1.55<=x<=1.91" in res.output
    res = CliRunner().invoke(main, ["model", "info", "--strength", "0", "--json"])
    assert res.exit_code == 2 and "strength" in res.output


def test_bench_physics_json_contract():
    res = CliRunner().invoke(main, ["bench", "physics", "--json", "--steps", "50", "--repeats", "2"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["mj_step_us"] > 0 and data["realtime_factor"] > 0 and data["finite"]


def test_render_writes_an_mp4(tmp_path):
    out = tmp_path / "gait.mp4"
    res = CliRunner().invoke(main, ["model", "render", "--out", str(out), "--duration", "0.3"])
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"
