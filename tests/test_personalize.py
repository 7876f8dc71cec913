"""The personalization protocol: what an algorithm may see, what it is told, how it is scored, and
that the optimizers are deterministic in their seed."""

from __future__ import annotations

import numpy as np
import pytest

from exo_hri_bench.envs.indego import IndegoEnv
from exo_hri_bench.personalize.protocol import DEPLOYABLE_INFO, run_wearer
from exo_hri_bench.personalize.track import make_personalizer


class Spy:
    """A third-party algorithm (module:Class): the ACPG, recording what it is shown."""

    name = "spy"

    def __init__(self) -> None:
        self.info_keys, self.outcomes, self.context, self.trials = set(), [], None, []

    def start(self, context):
        self.context, self.map = context, context["action_map"]

    def begin_trial(self, trial):
        self.trials.append(trial)

    def act(self, obs, info):
        self.info_keys |= set(info)
        return self.map.for_gain(1.0, float(obs[0]))

    def end_trial(self, outcome):
        self.outcomes.append(outcome)


class NotAnAlgorithm:
    def act(self, obs, info):
        return obs


@pytest.fixture(scope="module")
def env():
    e = IndegoEnv("population", split="test")
    yield e
    e.close()


@pytest.mark.slow
def test_an_algorithm_sees_only_what_a_device_has_and_is_scored_after_each_trial(env):
    spy = Spy()
    run = run_wearer(spy, env, user_index=3, seed=0, trials=2, score_episodes=1)
    assert spy.info_keys and spy.info_keys <= set(DEPLOYABLE_INFO)  # never ω_d, the score or the wearer
    assert "omega_desired" not in spy.info_keys and spy.trials == [0, 1]
    assert set(spy.context) >= {"task", "trials", "trial_s", "action_map", "seed", "observation_size"}
    assert [o["trial"] for o in spy.outcomes] == [0, 1]
    assert all(set(o) == {"trial", "return", "interaction_work_j", "duration_s"} for o in spy.outcomes)
    assert len(run["scores"]) == 3 and run["minutes"][0] == 0.0 and np.all(np.diff(run["minutes"]) > 0)
    # the ACPG does not adapt: its score is the same before and after the trials (paired scoring episodes)
    assert run["scores"][0] == run["scores"][1] == run["scores"][2]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cmaes", "bo"])
def test_an_optimizer_is_deterministic_in_its_seed(env, name):
    a = run_wearer(make_personalizer(name), env, user_index=1, seed=4, trials=2, score_episodes=1)
    b = run_wearer(make_personalizer(name), env, user_index=1, seed=4, trials=2, score_episodes=1)
    assert a["scores"] == b["scores"] and a["outcomes"] == b["outcomes"]


def test_a_third_party_algorithm_loads_by_module_and_class_and_a_bad_one_is_refused():
    assert type(make_personalizer("test_personalize:Spy")).__name__ == "Spy"
    with pytest.raises(ValueError, match="lacks"):
        make_personalizer("test_personalize:NotAnAlgorithm")
    with pytest.raises(ValueError, match="unknown personalization algorithm"):
        make_personalizer("annealing")


def test_the_summary_counts_minutes_to_ninety_percent_of_best_in_hindsight():
    from exo_hri_bench.personalize.track import summarize

    minutes = [0.0, 0.5, 1.0, 1.5, 2.0]
    runs = [{"agent": "a", "user_index": u, "seed": s, "minutes": minutes,
             "scores": [10.0, 50.0, 95.0 if u == 0 else 60.0, 95.0 if u == 0 else 70.0, 96.0 if u == 0 else 80.0]}
            for u in (0, 1) for s in (0, 1)]
    hindsight = [{"user_index": 0, "best": 100.0, "by_return": 95.0},
                 {"user_index": 1, "best": 100.0, "by_return": 40.0}]
    full = summarize(runs, hindsight, [0, 1], [0, 1], trials=4)
    rep = full["agents"]["a"]
    # the exhaustive search by the return: wearer 0 at 95 % of their best, wearer 1 at 40 %
    assert full["grid_by_return"]["wearers_at_target"] == 1
    assert full["grid_by_return"]["share_of_hindsight"] == pytest.approx(0.675)
    assert rep["minutes_to_target"] == {"0": [1.0, 1.0], "1": [None, None]}  # 95 ≥ 90 at trial 2; 80 never
    assert rep["wearers_within_target"] == 1 and not rep["every_wearer_within_target"]
    assert rep["score"][0][0] == 10.0 and rep["share_of_hindsight"][4][0] == pytest.approx(0.88)


@pytest.fixture(scope="module")
def track_run(tmp_path_factory):
    """One ``personalize`` command on one wearer, over a six-rule grid (the track's grid patched in
    this process before its forked workers start; the protocol is the same, with 60 episodes fewer
    each for the population policy and the bounds than the 30-rule grid's)."""
    from click.testing import CliRunner

    from exo_hri_bench.cli import main
    from exo_hri_bench.personalize import track

    out = tmp_path_factory.mktemp("track")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(track, "HINDSIGHT_GRID", track.HINDSIGHT_GRID[::5])
        res = CliRunner().invoke(main, ["personalize", "--agents", "acpg,bo", "--task", "population", "--trials",
                                        "1", "--seeds", "1", "--seed-offset", "7", "--score-episodes", "1", "--users",
                                        "2", "--workers", "2", "--out", str(out)])
    return out, res


@pytest.mark.slow
def test_the_command_writes_the_track_and_refuses_a_bad_algorithm(track_run, tmp_path):
    import json

    from click.testing import CliRunner

    from exo_hri_bench.cli import main

    out, res = track_run
    assert res.exit_code == 0, res.output
    report = json.loads((out / "personalize.json").read_text())
    assert set(report["agents"]) == {"acpg", "bo", "fixed"} and (out / "personalize.png").exists()
    assert report["cost"]["episodes"] > 0 and report["cost"]["episodes_per_s"] > 0
    assert report["hindsight"][0] >= 0 and len(report["runs"]) == 3
    assert report["seeds"] == [7] and {r["seed"] for r in report["runs"]} == {7}
    from exo_hri_bench.personalize.track import resummarize

    again = resummarize(out)  # the statistics recomputed from the stored runs: the same
    assert json.loads(json.dumps(again["agents"])) == json.loads(json.dumps(report["agents"]))
    assert again["cost"] == report["cost"]
    assert json.loads((out / "personalize.json").read_text())["runs"] == report["runs"]
    bad = CliRunner().invoke(main, ["personalize", "--agents", "annealing", "--out", str(tmp_path / "x")])
    assert bad.exit_code != 0 and "unknown personalization algorithm" in bad.output


def test_an_optimizer_starts_from_the_population_policy_it_is_given():
    """Before any trial the HILO optimizers stand by the context's population θ (or the ACPG
    without one), and their first proposal is that point (BO enqueues it, CMA-ES centres on it)."""
    from exo_hri_bench.personalize.algorithms import affine

    amap = IndegoEnv("population", split="test").action_map
    for name in ("cmaes", "bo"):
        a = make_personalizer(name)
        a.start({"seed": 0, "action_map": amap, "population_theta": [1.0, 0.3]})
        assert a._rule == affine([1.0, 0.3])
        b = make_personalizer(name)
        b.start({"seed": 0, "action_map": amap})
        assert b._rule == affine([0.0, 0.0])
    bo = make_personalizer("bo")
    bo.start({"seed": 0, "action_map": amap, "population_theta": [1.0, 0.3]})
    assert np.allclose(bo._proposal, [1.0, 0.3])


def test_a_fine_tuned_learner_needs_its_pretrained_agent_and_a_scratch_one_refuses_one():
    with pytest.raises(ValueError, match="needs pretrained"):
        make_personalizer("td3_ft")
    with pytest.raises(ValueError, match="takes no pretrained"):
        make_personalizer("td3_scratch", pretrained="somewhere")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["td3_ft", "sac_ft", "ppo_ft"])
def test_a_fine_tuned_learner_learns_inside_trials_only_and_is_deterministic(env, name, tmp_path):
    """It learns from the trial's steps (its policy's parameters change over a trial), not while it is
    scored (they do not change over the scoring episodes), and the same seed gives the same run."""
    import torch

    from exo_hri_bench.personalize.algorithms import LEARNERS
    from exo_hri_bench.personalize.learners import pretrain

    folder = pretrain(LEARNERS[name][0], "population", 0, tmp_path / "agent", steps=200)

    def params(alg):
        return torch.cat([p.detach().flatten().clone() for p in alg._model.policy.parameters()])

    alg = make_personalizer(name, pretrained=folder)
    seen = []

    class Watch:  # parameters before the run, after its first scoring, after the trial
        def __getattr__(self, item):
            return getattr(alg, item)

        def begin_trial(self, trial):
            seen.append(params(alg))
            alg.begin_trial(trial)

        def end_trial(self, outcome):
            alg.end_trial(outcome)
            seen.append(params(alg))

    first = run_wearer(Watch(), env, user_index=0, seed=0, trials=1, score_episodes=1)
    start = make_personalizer(name, pretrained=folder)
    start.start({"seed": 0, "action_map": env.action_map, "observation_size": 4})
    assert torch.equal(params(start), seen[0])  # scoring before the trial changed nothing
    assert not torch.equal(seen[0], seen[1])    # the trial did
    again = run_wearer(make_personalizer(name, pretrained=folder), env, user_index=0, seed=0, trials=1,
                       score_episodes=1)
    assert again["scores"] == first["scores"] and again["outcomes"] == first["outcomes"]


@pytest.mark.slow
def test_the_papers_td3_from_scratch_starts_at_the_acpg_and_learns_from_the_wearer(env):
    acpg = run_wearer(make_personalizer("acpg"), env, user_index=2, seed=0, trials=1, score_episodes=1)
    td3 = run_wearer(make_personalizer("td3_scratch"), env, user_index=2, seed=0, trials=1, score_episodes=1)
    assert td3["scores"][0] == acpg["scores"][0]  # its output layer starts at zero: the ACPG
    assert td3["outcomes"][0]["return"] != acpg["outcomes"][0]["return"]  # it explored in the trial


def test_the_leaderboard_hands_the_personalization_track_its_options(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from exo_hri_bench.cli import main
    from exo_hri_bench.personalize import track

    seen = {}

    def fake(agents, tasks, out_dir, **kw):
        seen.update(agents=agents, tasks=tasks, **kw)
        return {"rows": []}

    monkeypatch.setattr(track, "run_board", fake)
    res = CliRunner().invoke(main, ["leaderboard", "--track", "personalization", "--agents", "acpg,bo", "--tasks",
                                    "population,cohort", "--seeds", "2", "--trials", "3", "--score-episodes", "2",
                                    "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert seen == {"agents": ["acpg", "bo"], "tasks": ["population", "cohort"], "trials": 3, "seeds": 2,
                    "score_episodes": 2, "workers": 2}


@pytest.mark.slow
def test_the_personalization_board_tables_every_task_with_its_bounds(track_run, tmp_path, monkeypatch):
    """``run_board`` runs the track on each task into its folder and tables them (the track itself is
    the command's run above)."""
    import json

    from exo_hri_bench.personalize import track

    report = json.loads((track_run[0] / "personalize.json").read_text())
    calls = []
    monkeypatch.setattr(track, "run_track", lambda agents, task, out, **kw: calls.append((agents, task, out, kw))
                        or report)
    track.run_board(["acpg", "bo"], ["population"], tmp_path, trials=1, seeds=1)
    assert calls == [(["acpg", "bo"], "population", tmp_path / "population", {"trials": 1, "seeds": 1})]
    board = json.loads((tmp_path / "personalization.json").read_text())
    names = [r["agent"] for r in board["rows"]]
    assert set(names[:3]) == {"acpg", "bo", "fixed"}
    assert names[3:] == ["grid by return (bound)", "best in hindsight (bound)"]
    assert "| population | acpg | 1 |" in (tmp_path / "personalization.md").read_text()


def test_the_gain_over_the_algorithms_own_start_is_paired_by_wearer_with_an_interval_over_wearers():
    from exo_hri_bench.personalize.track import summarize

    minutes = [0.0, 0.5]
    users, seeds = list(range(6)), [0, 1]
    base = {u: 10.0 + 3.0 * u for u in users}  # wearers differ a lot; the method adds 2 to each
    runs = [{"agent": a, "user_index": u, "seed": s, "minutes": minutes,
             "scores": [base[u], base[u] + (2.0 + 0.1 * s if a == "m" else 0.0)]}
            for a in ("m", "fixed") for u in users for s in seeds]  # both start at the same policy
    hindsight = [{"user_index": u, "best": 40.0, "by_return": 20.0} for u in users]
    rep = summarize(runs, hindsight, users, seeds, trials=1)["agents"]
    d = rep["m"]["vs_population"]
    assert d["difference"][0] == pytest.approx(2.05) and d["apart"] and not d["below"]
    lo, hi = rep["m"]["score_over_wearers"][1:]  # the wearers' spread is in this interval
    assert hi - lo > 5.0
    assert rep["fixed"]["vs_population"]["difference"] == (0.0, 0.0, 0.0)
