"""Property-based fuzzing (hypothesis) of every surface a user types into: actions, task files, user
and scene configs, CLI arguments. Bounded so CI stays fast; ``exo-hri-bench bench fuzz`` runs the same
strategies for ten thousand cases and more, each in an isolated process."""

from __future__ import annotations

import time

import pytest
from hypothesis import HealthCheck, given, settings

from exo_hri_bench.cli import parse_command
from exo_hri_bench.perf import fuzz

fuzz.set_cli_parser(parse_command)
STRATEGIES = fuzz.strategies()
FEW = settings(max_examples=60, deadline=None, database=None, derandomize=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.slow
@pytest.mark.parametrize("surface", fuzz.SURFACES)
def test_no_input_crashes_hangs_or_leaks_a_nan(surface):
    """In-process: each case is ok or a clear error (run_case classifies the rest as uncaught or
    silent_nan, which fail here with the case hypothesis found)."""

    @FEW
    @given(STRATEGIES[surface])
    def check(case):
        assert fuzz.run_case(surface, case) in ("ok", "clear_error"), case

    check()


def test_the_classifier_tells_bad_outcomes_apart(monkeypatch):
    """run_case's verdicts are what they claim: a deep TypeError is uncaught, a NaN that comes out is
    silent_nan, a ConfigError is clear (so the property above can fail)."""
    from exo_hri_bench.validation import ConfigError

    def deep(case):
        return {}["missing"]

    def nan(case):
        return fuzz._run_episode_steps(_NaNEnv(), [0.0])

    def refused(case):
        raise ConfigError("X.y must lie in [0, 1] (got 2)")

    for runner, expected in ((deep, "uncaught"), (nan, "silent_nan"), (refused, "clear_error")):
        monkeypatch.setitem(fuzz._RUNNERS, "action", runner)
        assert fuzz.run_case("action", None) == expected


class _NaNEnv:
    def reset(self, seed=None):
        return [0.0], {}

    def step(self, action):
        return [float("nan")], 0.0, False, False, {}


@pytest.mark.slow
def test_isolated_runner_counts_crashes_and_hangs(monkeypatch):
    """A case that kills its process is a crash, one that never returns a hang; the runner goes on."""
    runner = fuzz.IsolatedRunner(timeout_s=3.0, cli_parser=parse_command)
    try:
        assert runner.run("cli", ["model", "info", "--height", "9"]) == "clear_error"
        assert runner.run("_crash", None) == "crash"
        assert runner.run("_hang", None) == "hang"
        assert runner.run("cli", ["bench", "envv"]) == "clear_error"
    finally:
        runner.close()


def _slow_start_parser():
    time.sleep(2.5)  # a worker whose start alone takes longer than a case may (a loaded machine)
    return parse_command


class _SlowToUnpickle:
    """Stands in for the CLI parser; unpickling it in the worker takes 2.5 s."""

    def __reduce__(self):
        return (_slow_start_parser, ())


@pytest.mark.slow
def test_a_slow_worker_start_is_not_a_hang():
    """The time limit counts from the worker's ready signal: a start slower than the limit (the CLI's
    imports on a busy machine) neither turns the first case nor the case after a hang into a hang."""
    runner = fuzz.IsolatedRunner(timeout_s=1.5, cli_parser=_SlowToUnpickle())
    try:
        assert runner.run("cli", ["model", "info", "--height", "9"]) == "clear_error"
        assert runner.run("_hang", None) == "hang"
        assert runner.run("cli", ["bench", "envv"]) == "clear_error"
    finally:
        runner.close()


@pytest.mark.slow
def test_fuzz_counts_add_up():
    res = fuzz.fuzz(8, seed=0, timeout_s=120, surfaces=("action", "cli"), cli_parser=parse_command)
    assert res["cases"] == 8 and sum(res["totals"].values()) == 8
    assert all(sum(row.values()) == 4 for row in res["per_surface"].values())
    assert res["totals"]["uncaught"] == res["totals"]["crash"] == res["totals"]["hang"] == 0


def test_the_packet_surface_sees_an_unauthenticated_command(monkeypatch):
    """With the wire's tag check disabled, a forged command reaches the supervisor, and the packet
    surface says so (so its zero means something)."""
    from exo_hri_bench.device import wire

    case = [("forge", 3, 1)]  # (3 % 8) + 1 = 4: a COMMAND under the wrong key
    assert fuzz.run_case("packet", case) == "ok"
    monkeypatch.setattr(wire.hmac, "compare_digest", lambda a, b: True)
    assert fuzz.run_case("packet", case) == "unauthenticated"


def test_the_config_surfaces_judge_accepted_values_against_physical_bounds(monkeypatch):
    """A validator loosened to accept a strength near zero is caught by the harness's own bounds."""
    from exo_hri_bench.model import anthropometry

    monkeypatch.setattr(anthropometry.UserConfig, "__post_init__", lambda self: None)
    assert fuzz.run_case("config", ("profile", {"body": {"strength": 1e-300}})) == "out_of_bounds"
