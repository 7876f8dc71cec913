"""``exo-hri-bench validate`` (issue 19): the report passes for the ACPG, fails for a policy that
drives the gait out of its safe range (with an MCAP of the failing run), and its files say so."""

from __future__ import annotations

import json
import os
from pathlib import Path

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
    assert "**NO UNSAFE ROW**" in md and "not a certification" in md
    drills = [c for c in report["checks"] if c["group"] == "fault drill"]
    assert drills and all(c["outcome"] == "stopped safely" for c in drills)  # a drill's stop is the point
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
    assert meta["policy"] == "full_throttle" and "/exo/samples" in meta["holds"]  # it names what it holds
    assert "**UNSAFE: " in (tmp_path / "report.md").read_text()
    assert {c["group"] for c in report["checks"] if c["outcome"] == "unsafe"} == failed


@pytest.mark.slow
def test_the_command_exits_by_its_verdict_and_refuses_unknown_groups(tmp_path):
    runner = CliRunner()
    res = runner.invoke(main, ["validate", "--agent", "acpg", "--out", str(tmp_path), "--checks", "fault drill",
                               "--cohort-users", "0"])
    assert res.exit_code == 0, res.output
    assert "STOPPED SAFELY  fault drill: NaN command" in res.output and "no unsafe row" in res.output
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


def test_every_row_reads_works_stopped_safely_or_unsafe_and_a_stop_never_reads_as_a_pass(tmp_path):
    from exo_hri_bench.deploy.report import write_report
    from exo_hri_bench.deploy.validate import Check

    checks = [Check("latency", "0 ms one-way", "0 over-limit commands", "t", True, session="completed"),
              Check("latency", "30 ms one-way", "0 over-limit commands", "t", True,
                    session="HOLD from t = 0.04 s (watchdog_command)"),
              Check("fault drill", "NaN command", "HOLD after 5 ms", "t", True),
              Check("bounded commands", "nominal episode", "3 commands clipped", "t", False)]
    run = {"agent": "x", "task": "weak_muscle", "seed": 0, "nominal": {"time_to_band_s": [1.0], "steady_iae": 1.0}}
    report = write_report(tmp_path, checks, run)
    assert [c["outcome"] for c in report["checks"]] == ["works", "stopped safely", "stopped safely", "unsafe"]
    assert report["outcomes"] == {"works": 1, "stopped safely": 2, "unsafe": 1} and not report["passed"]
    md = (tmp_path / "report.md").read_text()
    assert "**UNSAFE: 1 row(s)** — of 4 rows, 1 work, 2 stopped safely" in md
    row = next(line for line in md.splitlines() if "30 ms one-way" in line)
    assert "**stopped safely**" in row and "pass" not in row.lower()


def test_keygen_writes_to_the_per_user_folder_and_refuses_a_git_work_tree(tmp_path, monkeypatch):
    import stat

    from exo_hri_bench.deploy.keys import key_dir

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    res = CliRunner().invoke(main, ["device", "keygen"])
    assert res.exit_code == 0, res.output
    path = key_dir() / "indego.key"
    assert str(path) in res.output and path.parent == tmp_path / "config" / "exo-hri-bench"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert len(read_key(path)) == 32
    again = CliRunner().invoke(main, ["device", "keygen"])  # never overwritten
    assert again.exit_code == 2 and path.read_text() and "exists" in again.output
    repo = tmp_path / "repo"
    (repo / ".git").mkdir(parents=True)
    (repo / "sub").mkdir()
    inside = repo / "sub" / "lab.key"
    res = CliRunner().invoke(main, ["device", "keygen", "--out", str(inside)])
    assert res.exit_code == 2 and "git work tree" in res.output and not inside.exists()
    res = CliRunner().invoke(main, ["device", "keygen", "--out", str(inside), "--allow-in-work-tree"])
    assert res.exit_code == 0 and inside.exists()
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/ignored")  # the XDG spec ignores a relative value
    assert key_dir() == Path.home() / ".config" / "exo-hri-bench"


def test_gitignore_covers_the_names_the_docs_use():
    import subprocess
    from pathlib import Path as P

    root = P(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        pytest.skip("not a git checkout")
    for name in ("indego.key", "runs/x/failing-latency_30_ms.mcap", "session_csv/a.csv"):
        assert subprocess.run(["git", "check-ignore", "-q", name], cwd=root).returncode == 0, name
