"""Each failure of the hostile-input report (issue 16) as a test: crashes, hangs, numbers as strings,
unbounded sizes, loader edge cases, CLI tracebacks, untrustworthy leaderboard cells, orphaned workers,
and pickling mid-episode. Every one of these failed before the fix."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from click.testing import CliRunner

from exo_hri_bench import leaderboard as lb
from exo_hri_bench.cli import main
from exo_hri_bench.envs.indego import IndegoEnv
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.specs.scenarios import parse_paper_scenario
from exo_hri_bench.specs.taskspec import RandomSchedule, load_task, parse_task
from exo_hri_bench.user.interacting import check_step_counts
from exo_hri_bench.validation import ConfigError


def _task(name: str = "weak_muscle") -> dict:
    return json.loads(load_task.__globals__["_read"](f"{name}.json"))


def _paper(name: str = "weak") -> dict:
    from importlib import resources

    return json.loads(resources.files("exo_hri_bench.tasks").joinpath("paper", f"{name}.json").read_text())


def _patched(doc: dict, path: str, value) -> str:
    target = doc
    *head, last = path.split(".")
    for key in head:
        target = target[key]
    target[last] = value
    return json.dumps(doc)


# 1. a hard crash (SIGFPE in csrc/plant.c) ------------------------------------------------------------
def test_a_vanishing_solve_rate_is_refused_at_load():
    with pytest.raises(ConfigError, match=r"fuzz.json.*rate_hz must lie in \[1, 200\] Hz"):
        parse_task(_patched(_task(), "user.rate_hz", 1e-300), source="fuzz.json")


@pytest.mark.slow
def test_the_compiled_plant_checks_its_step_counts_as_python_does():
    """A user whose clock would divide by zero in C is refused by the compiled plant with the Python
    user's error (run in a child: a regression would be a SIGFPE)."""
    with pytest.raises(ConfigError, match="every of 0 physics steps"):
        check_step_counts({"every": 0, "period": 100, "pulse": 40, "perception": 60, "neural": 4}, "InteractingUser")
    code = textwrap.dedent("""
        from exo_hri_bench import native
        from exo_hri_bench.envs.indego import IndegoEnv
        from exo_hri_bench.simulator.plant import CompiledPlant
        from exo_hri_bench.validation import ConfigError
        env = IndegoEnv("weak_muscle"); env.reset(seed=0)
        loop = env.episode
        loop.device.user._every = 0
        try:
            CompiledPlant(loop.physics, loop.device, loop.device.user, 20, ())
        except ConfigError as exc:
            print("refused:", exc)
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "refused: compiled plant: the user's every of 0" in run.stdout or "no native" in run.stdout


# 2. hangs ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("low", "high", "change"), [(1.6, 2.3, 0.4), (1.6, 1.75, 0.149)])
def test_schedules_that_could_hang_are_refused(low, high, change):
    with pytest.raises(ConfigError, match="min_change"):
        RandomSchedule(low=low, high=high, min_change=change)
    doc = _task("changing_intent")
    doc["random_schedule"] = {"n_segments": 4, "low": low, "high": high, "min_change": change}
    with pytest.raises(ConfigError, match="changing_intent.json.*min_change"):
        parse_task(json.dumps(doc), source="changing_intent.json")


def test_every_valid_schedule_draws_quickly():
    """At the largest min_change allowed, from any start, a draw finishes (the bound that makes it so)."""
    rs = RandomSchedule(n_segments=20, low=1.6, high=1.75, min_change=0.4 * 0.15)
    t0 = time.perf_counter()
    for seed in range(200):
        for start in (1.5, 1.675, 1.6, 1.75):
            w = np.array((start,) + rs.draw(np.random.default_rng(seed), start))
            assert np.all(np.abs(np.diff(w)) >= rs.min_change - 1e-4)
    assert time.perf_counter() - t0 < 30.0


def test_an_unreachable_ray_address_fails_fast():
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="no Ray cluster reachable at 127.0.0.1:1"):
        lb.check_ray_address("127.0.0.1:1", timeout_s=5.0)
    assert time.perf_counter() - t0 < 15.0
    with pytest.raises(ValueError, match="host:port"):
        lb.check_ray_address("nowhere")


# 3. numbers as strings and booleans ---------------------------------------------------------------------
@pytest.mark.parametrize(("path", "value", "field"), [
    ("segment_s", "10", "segment_s"), ("user.body.strength", True, "strength"), ("version", "1", "version"),
    ("name", 5, "name"), ("description", ["x"], "description"), ("user.effort_nm", "1.5", "effort_nm"),
    ("train_schedule", [2.0, "1.7", 2.0], "train_schedule"),
])
def test_numbers_must_be_numbers(path, value, field):
    with pytest.raises(ConfigError, match=field):
        parse_task(_patched(_task(), path, value), source="t.json")


@pytest.mark.parametrize("action", ["0.5", 0.5 + 1j, np.zeros((1, 1, 1)), np.array([True]), [0.1, 0.2], None])
def test_actions_must_be_one_real_number(action):
    env = PaperEnv("weak")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="PaperEnv.step: action"):
        env.step(action)
    env.step(np.array([0.1], np.float32))  # the refusal lost nothing


# 4. no upper bounds --------------------------------------------------------------------------------------
@pytest.mark.parametrize(("path", "value", "field"), [
    ("segment_s", 1e6, "segment_s"), ("segment_s", 1e-4, "segment_s"), ("user.pulse_energy_j", 1e300, "pulse_energy_j"),
    ("user.reaction_delay_s", 1e6, "reaction_delay_s"),
])
def test_paper_scenarios_are_bounded(path, value, field):
    with pytest.raises(ConfigError, match=field):
        parse_paper_scenario(_patched(_paper(), path, value), source="p.json")


@pytest.mark.parametrize(("path", "value", "field"), [
    ("user.neural_delay_s", 1e6, "neural_delay_s"), ("user.reaction_delay_s", 1e6, "reaction_delay_s"),
    ("user.effort_weight", 0, "effort_weight"), ("user.body.height_m", 1.4, "height_m"),
    ("user.body.height_m", 2.0, "height_m"), ("segment_s", 1e6, "segment_s"),
])
def test_task_files_are_bounded(path, value, field):
    with pytest.raises(ConfigError, match=field):
        parse_task(_patched(_task(), path, value), source="t.json")


def test_random_schedule_segments_are_capped():
    doc = _task("changing_intent")
    doc["random_schedule"]["n_segments"] = 10**6
    with pytest.raises(ConfigError, match="n_segments must lie in"):
        parse_task(json.dumps(doc), source="c.json")


# 5. loader edge cases ------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", ["null", "42", '"x"', "[]", "[" * 100_000 + "]" * 100_000, '{"name": NaN}',
                                  "\udcff"])
def test_any_file_is_a_config_error_naming_the_file(text):
    with pytest.raises(ConfigError, match="bad.json"):
        parse_task(text, source="bad.json")
    with pytest.raises(ConfigError, match="bad.json"):
        parse_paper_scenario(text, source="bad.json")


def test_a_held_out_file_that_is_a_folder_or_a_path_is_a_config_error(tmp_path):
    doc = _task("cohort")
    doc["heldout_file"] = "../../etc/passwd"
    with pytest.raises(ConfigError, match="heldout_file"):
        parse_task(json.dumps(doc), source="c.json")
    (tmp_path / "dir.json").mkdir()
    doc["heldout_file"] = "dir.json"
    with pytest.raises(ConfigError, match="dir.json.*cannot be read"):
        parse_task(json.dumps(doc), source="c.json", read=lambda name: (tmp_path / name).read_text())


def test_errors_name_the_field_not_a_comparison():
    with pytest.raises(ConfigError) as err:
        parse_task(_patched(_task(), "user.band_rad_s", "0.1"), source="t.json")
    assert "band_rad_s" in str(err.value) and "not supported" not in str(err.value)


def test_paper_schedules_must_have_equal_lengths():
    with pytest.raises(ConfigError, match="same length"):
        parse_paper_scenario(_patched(_paper(), "test_schedule_rad_s", [1.7, 2.0]), source="p.json")


# 6. CLI tracebacks ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [
    ["reproduce", "--scenario", "weak", "--out", "o", "--seed", "-1"],
    ["rollout", "--task", "weak_muscle", "--out", "o", "--seed", "-1"],
    *[["bench", b, "--seed", "-1"] for b in ("integrator", "estimator", "env", "push", "behaviour", "fuzz")],
    ["reproduce", "--scenario", "weak", "--out", ""],
    ["model", "render", "--out", "x.txt"],
    ["leaderboard", "--agents", "", "--tasks", "weak_muscle", "--out", "o"],
    ["leaderboard", "--agents", "acpg,acpg", "--tasks", "weak_muscle", "--out", "o"],
    ["leaderboard", "--agents", "acpg", "--tasks", "weak_muscle,weak_muscle", "--out", "o"],
    ["rollout", "--task", "weak_muscle", "--out", "afile/sub"],
])
def test_bad_arguments_are_usage_errors_naming_the_argument(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and "Invalid value for '--" in res.output


def test_an_unreachable_ray_address_is_a_usage_error(tmp_path):
    t0 = time.perf_counter()
    res = CliRunner().invoke(main, ["leaderboard", "--agents", "acpg", "--tasks", "weak_muscle", "--backend", "ray",
                                    "--address", "127.0.0.1:1", "--out", str(tmp_path / "lb"), "--no-progress"])
    assert res.exit_code == 2 and "no Ray cluster reachable" in res.output
    assert time.perf_counter() - t0 < 60.0


# 7. leaderboard cells you can trust ------------------------------------------------------------------------
TINY = dict(tasks=["weak_muscle"], seeds=1, budget_steps=0, eval_episodes=1, workers=1, progress=False,
            plots=False)


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["garbage", "list", "episodes", "folder", "edited"])
def test_a_damaged_cell_is_named_moved_aside_and_recomputed(damage, tmp_path, caplog):
    out = tmp_path / "lb"
    first = lb.run_leaderboard(["acpg"], out_dir=out, **TINY)
    cell = out / "cells" / "acpg__weak_muscle__b0__seed0.json"
    good = json.loads(cell.read_text())
    if damage == "garbage":
        cell.write_bytes(os.urandom(300))
    elif damage == "list":
        cell.write_text("[1, 2]")
    elif damage == "episodes":
        cell.write_text(json.dumps({**good, "episodes": ["junk"]}))
    elif damage == "folder":
        cell.unlink()
        cell.mkdir()
    else:  # a score edited by hand, config hash kept
        good["episodes"][0]["score"] = 99.0
        cell.write_text(json.dumps(good))
    with caplog.at_level("WARNING"):
        again = lb.run_leaderboard(["acpg"], out_dir=out, **TINY)
    assert str(cell) in caplog.text and "moved to" in caplog.text
    assert len(list((out / "cells" / "rejected").iterdir())) == 1
    assert again["rows"][0]["score"] == first["rows"][0]["score"]
    assert json.loads(cell.read_text())["content_digest"] == lb.content_digest(json.loads(cell.read_text()))


_PARENT = textwrap.dedent("""
    import faulthandler, signal, sys
    # Ctrl-C raises KeyboardInterrupt even where this process was started with SIGINT ignored (a
    # background job); SIGUSR1 dumps every thread's stack, for the test's report of a hang
    signal.signal(signal.SIGINT, signal.default_int_handler)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    from exo_hri_bench.leaderboard import run_leaderboard
    # cells of minutes each: a worker that outlived its parent would still be running them
    run_leaderboard(["acpg", "random"], ["fatigue"], 1, sys.argv[1], budget_steps=0,
                    eval_episodes=500, workers=2, progress=False, plots=False)
""")


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        kids.append(int(entry))
            except (OSError, ValueError, IndexError):
                pass
    return kids


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL, signal.SIGINT])
def test_workers_die_with_their_parent(sig, tmp_path):
    log = open(tmp_path / "parent.log", "w")  # noqa: SIM115  (closed below)
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, str(tmp_path / "lb")], stderr=log)
    try:
        deadline = time.monotonic() + 120
        while len(_children(parent.pid)) < 3 and time.monotonic() < deadline:  # 2 workers + resource tracker
            time.sleep(0.2)
        kids = _children(parent.pid)
        assert len(kids) >= 2, "the pool never started"
        time.sleep(2.0)  # the workers are importing or running cells
        os.kill(parent.pid, sig)
        try:
            parent.wait(timeout=60)
        except subprocess.TimeoutExpired:  # say where it hangs
            os.kill(parent.pid, signal.SIGUSR1)
            time.sleep(2.0)
            log.flush()
            raise AssertionError(f"the leaderboard did not exit on {signal.Signals(sig).name} within 60 s; its "
                                 f"stacks:\n{(tmp_path / 'parent.log').read_text()[-6000:]}") from None
        deadline = time.monotonic() + 10
        while any(_alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [k for k in kids if _alive(k)], f"workers outlived their parent ({signal.Signals(sig).name})"
    finally:
        if parent.poll() is None:
            parent.kill()
        log.close()


# 8. pickling a physics env mid-episode ----------------------------------------------------------------------
def test_an_env_unpickled_mid_episode_says_it_must_be_reset():
    env = IndegoEnv("weak_muscle")
    env.reset(seed=3)
    env.step(np.array([0.1], np.float32))
    copy = pickle.loads(pickle.dumps(env))
    with pytest.raises(RuntimeError, match="unpickled from one in mid-episode.*call reset"):
        copy.step(np.array([0.1], np.float32))
    copy.reset(seed=3)
    copy.step(np.array([0.1], np.float32))
    fresh = IndegoEnv("weak_muscle")
    with pytest.raises(RuntimeError, match="before the first reset"):
        fresh.step(np.array([0.1], np.float32))
