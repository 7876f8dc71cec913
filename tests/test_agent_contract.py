"""Agents named on the command line or loaded from a folder must be agents, and an agent that breaks
its contract — raises, or thinks too long — stops validate and rollout with a clear error (issue 31)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from click.testing import CliRunner

from baselines.acpg import ACPGAgent
from baselines.base import AgentError
from baselines.registry import agent_class
from exo_hri_bench.cli import main
from exo_hri_bench.deploy.validate import load_policy, run_trial


@pytest.mark.parametrize("name, message", [
    ("os:system", "not a class"),
    ("json:JSONDecoder", "not an agent"),
    ("a:b:c", "one colon"),
    ("../evil:Agent", "dotted names"),
    ("no_such_module_xyz:Agent", "cannot import"),
])
def test_module_class_must_name_an_agent_class(name, message):
    with pytest.raises(ValueError, match=message):
        agent_class(name)


def test_a_saved_folder_naming_a_non_agent_is_refused(tmp_path):
    (tmp_path / "agent.json").write_text(json.dumps({"name": "os:system"}))
    with pytest.raises(ValueError, match="not a class"):
        load_policy(str(tmp_path), "weak_muscle", 0, 0)


class _Raises(ACPGAgent):
    def act(self, obs, info):
        raise ZeroDivisionError("inside the agent")


class _TrainRaises(ACPGAgent):
    def train(self, env_factory, budget_steps, seed):
        raise KeyError("inside train")


class _Slow(ACPGAgent):
    def act(self, obs, info):
        time.sleep(0.05)
        return super().act(obs, info)


def test_an_agent_raising_in_act_is_an_agent_error():
    agent = _Raises()
    agent.train(lambda: __import__("exo_hri_bench.envs.indego", fromlist=["IndegoEnv"]).IndegoEnv("weak_muscle"),
                0, 0)
    with pytest.raises(AgentError, match=r"act\(\) raised ZeroDivisionError: inside the agent"):
        run_trial(agent, "weak_muscle", 0, link=None)


def test_an_agent_raising_in_train_is_an_agent_error(monkeypatch):
    import tests.test_agent_contract as here

    with pytest.raises(AgentError, match=r"train\(\) raised KeyError"):
        load_policy(f"{here.__name__}:_TrainRaises", "weak_muscle", 0, 0)


def test_a_decision_past_the_deadline_stops_the_episode_within_seconds():
    from exo_hri_bench.envs.indego import IndegoEnv

    agent = _Slow()
    agent.train(lambda: IndegoEnv("weak_muscle"), 0, 0)
    t0 = time.perf_counter()
    with pytest.raises(AgentError, match="deadline is 0.01 s"):
        run_trial(agent, "weak_muscle", 0, link=None, decision_deadline_s=0.01)
    assert time.perf_counter() - t0 < 30.0  # (the first decision stops it; slack for a loaded machine)


def test_validate_reports_a_broken_agent_as_an_error_not_a_traceback(tmp_path):
    res = CliRunner().invoke(main, ["validate", "--agent", "tests.test_agent_contract:_Raises", "--out",
                                    str(tmp_path), "--checks", "fault drill", "--cohort-users", "0"])
    assert res.exit_code == 2 and "act() raised ZeroDivisionError" in res.output, res.output


@pytest.mark.parametrize("argv", [
    ["rollout", "--task", "weak_muscle", "--agent", "os:system", "--no-video"],
    ["validate", "--agent", "json:JSONDecoder"],
])
def test_the_cli_refuses_non_agents_by_name(argv, tmp_path):
    res = CliRunner().invoke(main, [*argv, "--out", str(tmp_path)])
    assert res.exit_code == 2 and "error:" in res.output, res.output
    assert "Traceback" not in res.output


@pytest.mark.parametrize("argv", [
    ["model", "render", "--out", "/proc/x.mp4"],
    ["validate", "--agent", "acpg", "--out", ""],
])
def test_output_paths_that_cannot_be_written_are_usage_errors(argv):
    res = CliRunner().invoke(main, argv)
    assert res.exit_code == 2 and "Invalid value for '--out'" in res.output, res.output


@pytest.mark.slow
def test_a_slow_agent_keeps_lockstep_parity_over_udp():
    """Lockstep waits for its host: a decision that takes longer than a second leaves the episode
    identical to the in-process one (the device never advances on its own)."""
    from exo_hri_bench.envs.indego import IndegoEnv

    class Pauses(ACPGAgent):
        calls = 0

        def act(self, obs, info):
            Pauses.calls += 1
            if Pauses.calls == 25:
                time.sleep(1.3)
            return super().act(obs, info)

    agent = Pauses()
    agent.train(lambda: IndegoEnv("weak_muscle"), 0, 0)
    reference = run_trial(agent, "weak_muscle", 0, link=None, decision_deadline_s=5.0)
    Pauses.calls = 0
    over_udp = run_trial(agent, "weak_muscle", 0, link="udp", decision_deadline_s=5.0)
    for k, v in reference["record"].items():
        assert np.array_equal(v, over_udp["record"][k]), k


@pytest.mark.slow
def test_rollout_says_what_it_trains_before_it_starts(tmp_path):
    res = CliRunner().invoke(main, ["rollout", "--task", "weak_muscle", "--agent", "acpg", "--out", str(tmp_path),
                                    "--no-video"])
    assert res.exit_code == 0 and res.output.startswith("acpg on weak_muscle: training (0 env steps"), res.output
