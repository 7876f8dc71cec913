"""The benchmark's score (score version 2, docs/scoring.md): its parts on hand-made gaits, and the
bound it exists for — no policy that reads no observation collects it — on the population task."""

from __future__ import annotations

import numpy as np
import pytest

from exo_hri_bench.icpg import metrics

DT = 0.005


def _trace(fn, duration_s):
    t = np.arange(1, round(duration_s / DT) + 1) * DT
    return t, np.array([fn(x) for x in t])


def test_a_gait_held_in_the_band_scores_by_how_soon_it_got_there():
    # two 10 s segments; ω reaches ω_d 1.0 s (then 4.0 s) into each and stays
    sched, band = (1.8, 2.2), 0.05
    t, w = _trace(lambda x: 1.5 if x <= 1.0 else 1.8 if x <= 10.0 else 2.0 if x <= 14.0 else 2.2, 20.0)
    m = metrics.wearer_metrics(t, w, sched, 10.0, band)
    assert m["time_to_settle_s"] == pytest.approx([1.0, 4.0])
    assert m["settled"] == pytest.approx([0.9, 0.6])
    # time in band after the 2 s allowance: all of the first window, (10 - 4) / (10 - 2) of the second
    assert m["time_in_band"] == pytest.approx([1.0, 6.0 / 8.0], abs=1e-3)
    assert m["error_outside_band_rad_s"][0] == 0.0
    assert m["error_outside_band_rad_s"][1] == pytest.approx((0.2 - band) * 2.0 / 8.0, rel=1e-3)
    assert m["score"] == pytest.approx(100 * np.mean([0.5 * 1.0 + 0.5 * 0.9, 0.5 * 0.75 + 0.5 * 0.6]), abs=0.1)


def test_a_sweep_through_the_band_and_a_near_miss_collect_almost_nothing():
    sched, band = (1.8,), 0.05
    # a ramp through the band: in it for 2·band / rate = 1.25 s of the 8 s window
    t, sweep = _trace(lambda x: 1.4 + 0.08 * x, 10.0)
    m = metrics.wearer_metrics(t, sweep, sched, 10.0, band)
    assert m["time_in_band"][0] == pytest.approx(1.25 / 8.0, abs=0.01) and m["settled"] == [0.0]
    assert m["score"] < 8.0
    # the paper's "reached and held 1 s" credits the same sweep with the segment's whole half
    assert metrics.time_to_band(t, sweep, np.full_like(t, 1.8), band, [0.0]) == [pytest.approx(4.375, abs=0.01)]
    # a gait just outside the band: no credit, its error is the distance beyond the band
    t, near = _trace(lambda x: 1.8 + 1.5 * band, 10.0)
    m = metrics.wearer_metrics(t, near, sched, 10.0, band)
    assert m["score"] == 0.0 and m["error_outside_band_rad_s"] == [pytest.approx(0.5 * band)]


def test_segments_of_their_own_lengths_and_effort_per_segment():
    sched, lengths = (1.8, 2.0, 1.6), (8.0, 12.0, 9.5)
    starts, ends = metrics.segment_bounds(3, lengths)
    assert list(starts) == [0.0, 8.0, 20.0] and list(ends) == [8.0, 20.0, 29.5]
    t, w = _trace(lambda x: sched[int(metrics.segment_index(x - 1e-9, starts))], 29.5)
    act = np.where(t <= 8.0, 2.0, 0.5)[:, None] * np.ones((1, 4)) / 4  # Σ a² per sample: 2 or 0.5
    m = metrics.wearer_metrics(t, w, sched, lengths, 0.05, activation_sq=act)
    assert m["time_in_band"] == [1.0, 1.0, 1.0] and m["time_to_settle_s"] == [0.0, 0.0, 0.0]
    assert m["effort_activation"] == pytest.approx([2.0, 0.5, 0.5], rel=2e-3)  # a sample at a change: either side
    assert m["score"] == pytest.approx(100.0)
    with pytest.raises(ValueError, match="segment_s"):
        metrics.segment_bounds(3, (8.0, 12.0))


def _episodes(env, act, n):
    scores, old = [], []
    for u in range(n):
        obs, info = env.reset(seed=500 + u, options={"user_index": u})
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(act(obs, info))
            done = term or trunc
        m = info["episode_metrics"]
        scores.append(metrics.score_of(m))
        old.append(metrics.paper_score(m["time_to_band_s"], m["steady_iae"]))
    return float(np.mean(scores)), float(np.mean(old))


@pytest.mark.slow
def test_no_open_loop_policy_collects_the_population_score():
    """On the ranking task's held-out users, the tuned open-loop probe and a slow sweep through the
    whole range (the clock-only policy that gamed score version 1) stay below 10 % of the
    oracle–random range. Under the old "touched once" score the sweep collects more than that:
    reverting the score fails this test."""
    from baselines.base import ActionMap
    from baselines.registry import make_agent
    from exo_hri_bench.envs.indego import IndegoEnv

    env = IndegoEnv("population", split="test")
    amap = ActionMap.of(env)
    n = len(env.task_spec.heldout_users)

    def sweep(obs, info):  # 1.0 → 2.5 rad/s over 30 s, whatever the wearer does
        return amap.for_energy(env.energy_for_frequency(1.0 + 1.5 * min(float(info["time_s"]) / 30.0, 1.0)))

    def trained(name):
        agent = make_agent(name)
        agent.train(lambda: IndegoEnv("population", split="train"), 0, 0)
        return agent.act

    res = {name: _episodes(env, act, n) for name, act in (("oracle", trained("oracle")), ("random", trained("random")),
                                                          ("open_loop", trained("open_loop")), ("sweep", sweep))}
    env.close()

    def normalized(name, k):
        return (res[name][k] - res["random"][k]) / (res["oracle"][k] - res["random"][k])

    assert res["oracle"][0] > 90.0
    for name in ("open_loop", "sweep"):
        assert normalized(name, 0) <= 0.10, (name, res)
    assert normalized("sweep", 1) > 0.10, res  # what score version 1 gave it
