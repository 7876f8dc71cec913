"""``exo-hri-bench validate`` (issue 19): the report passes for the ACPG, fails for a policy that
drives the gait out of its safe range (with an MCAP of the failing run), and its files say so."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from exo_hri_bench.cli import main
from exo_hri_bench.deploy.keys import read_key, write_key
from exo_hri_bench.deploy.validate import validate
from exo_hri_bench.device.recording import read_metadata, read_topic


class FullThrottle:
    """E_eff at the top of its range all the time: ω pinned at the barrier, references past the joints."""

    name, privileged = "full_throttle", False

    def act(self, obs, info):
        return np.array([1.0], np.float32)


@pytest.mark.slow
def test_the_acpg_passes_parity_bounds_drills_and_timing(tmp_path):
    report = validate("acpg", "weak_muscle", tmp_path, groups=("fault drill",), cohort_users=0)
    assert report["passed"], [c for c in report["checks"] if not c["passed"]]
    by = {(c["group"], c["name"]): c for c in report["checks"]}
    assert by[("parity", "loopback UDP lockstep == in-process episode")]["value"] == "bit for bit"
    causes = {"policy process killed": "watchdog_command", "link cut for 100 ms": "watchdog_command",
              "NaN command": "non_finite_command", "out-of-range command": "out_of_range_command"}
    for name, cause in causes.items():
        drill = by[("fault drill", name)]["detail"]
        assert drill["hold_latency_s"] <= 0.060 and drill["latched"] and drill["rearmed"]
        assert drill["fault"] == cause, (name, drill["fault"])  # each drill stopped for what it names
    assert by[("fault drill", "policy process killed")]["detail"]["hold_latency_s"] == pytest.approx(0.050)
    md = (tmp_path / "report.md").read_text()
    assert "**PASSED**" in md and "not a certification" in md
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["versions"]["exo_hri_bench"] and doc["seed"] == 0 and not doc["recordings"]


@pytest.mark.slow
def test_a_policy_that_leaves_the_safe_range_fails_and_its_run_is_recorded(tmp_path):
    report = validate(FullThrottle(), "weak_muscle", tmp_path, groups=())
    assert not report["passed"]
    failed = {c["group"] for c in report["checks"] if not c["passed"]}
    assert "bounded commands" in failed  # references past the joints: clipped; ω outside the safe range
    assert "parity" in failed  # the supervisor changed the commands, so the device episode differs
    assert report["recordings"] and all((tmp_path / r).is_file() for r in report["recordings"])
    mcap = tmp_path / report["recordings"][0]
    samples = read_topic(mcap, "/exo/samples")
    assert len(samples) > 100 and read_topic(mcap, "/safety/events")
    actions = read_topic(mcap, "/agent/action")
    assert len(actions) == 300 and actions[0][1]["action"] == [1.0]
    assert len(read_topic(mcap, "/controller/estimate")) == 300 and read_topic(mcap, "/exo/status")
    meta = read_metadata(mcap)
    assert meta["task"] == "weak_muscle" and meta["git_commit"] and not any("key" in k for k in meta)
    assert "**FAILED**" in (tmp_path / "report.md").read_text()


@pytest.mark.slow
def test_the_command_exits_by_its_verdict_and_refuses_unknown_groups(tmp_path):
    runner = CliRunner()
    res = runner.invoke(main, ["validate", "--agent", "acpg", "--out", str(tmp_path), "--checks", "fault drill",
                               "--cohort-users", "0"])
    assert res.exit_code == 0, res.output
    assert "PASS  fault drill: NaN command" in res.output
    res = runner.invoke(main, ["validate", "--agent", "acpg", "--out", str(tmp_path), "--checks", "vibes"])
    assert res.exit_code == 2 and "unknown check groups" in res.output
    res = runner.invoke(main, ["validate", "--agent", str(tmp_path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "no saved agent here" in res.output


def test_key_files_are_checked(tmp_path):
    key = read_key(write_key(tmp_path / "k"))
    assert len(key) == 32
    with pytest.raises(FileExistsError):
        write_key(tmp_path / "k")
    cases = {"short": "ab" * 31, "not hex": "zz" * 32}
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        p.chmod(0o600)
        with pytest.raises(ValueError, match=str(p)):
            read_key(p)
    loose = tmp_path / "loose"
    loose.write_text("ab" * 32)
    os.chmod(loose, 0o644)
    with pytest.raises(ValueError, match="owner only"):
        read_key(loose)
    res = CliRunner().invoke(main, ["device", "serve", "--port", "9", "--key-file", str(loose)])
    assert res.exit_code == 2 and "owner only" in res.output


@pytest.mark.slow
def test_a_leaderboard_saved_agent_is_validated_from_its_folder(tmp_path):
    from exo_hri_bench.leaderboard import run_leaderboard

    run_leaderboard(["acpg"], ["weak_muscle"], 1, tmp_path / "board", eval_episodes=1, progress=False, plots=False,
                    workers=1, save_agents=True)
    folder = tmp_path / "board" / "agents" / "acpg__weak_muscle__b1500__seed0"
    assert (folder / "agent.json").is_file()
    report = validate(str(folder), "weak_muscle", tmp_path / "v", groups=("fault drill",), cohort_users=0)
    assert report["passed"] and report["agent"].startswith("acpg (saved")


def test_the_out_of_range_drill_commands_past_what_a_clip_absorbs():
    """At any posture (here the hip at 0 rad, where q + 2 rad lies inside the range's tolerance and
    would be clipped and applied) the drill's command is beyond the range plus the tolerance."""
    from types import SimpleNamespace

    from exo_hri_bench.control.episode import LoopConfig
    from exo_hri_bench.deploy.validate import _drill_out_of_range
    from exo_hri_bench.model.physics import make_physics
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.simulator.device import simulated_device
    from exo_hri_bench.simulator.endpoint import device_limits
    from exo_hri_bench.specs.taskspec import load_task

    spec = load_task("weak_muscle")
    device = simulated_device(make_physics(SceneConfig(user=spec.user.body)), spec.user, LoopConfig().sensor_config())
    lim = device_limits(device)
    sent = []
    exo = SimpleNamespace(exchange=lambda cmd: sent.append(np.array(cmd)), idle=lambda n: None)
    ep = SimpleNamespace(supervisor=SimpleNamespace(limits=lim),
                         device=SimpleNamespace(physics=SimpleNamespace(exo_joint_angles=lambda: np.zeros(4))))
    _drill_out_of_range(exo, ep)
    cmd = sent[0][0]
    assert np.any(cmd > np.array(lim.position_high) + lim.range_tolerance) or \
        np.any(cmd < np.array(lim.position_low) - lim.range_tolerance), cmd
