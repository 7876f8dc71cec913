"""The task-design diagnostics: pulse windows and AUC on known data, and both diagnostics end to end
on the reduced env (whose pulses are noise-free, so its intent is perfectly observable)."""

from __future__ import annotations

import numpy as np
import pytest

from exo_hri_bench.perf import diagnostics as dg


def test_pulse_windows_cut_runs_and_measure_the_observed_change():
    #            reset  push push relax x4          resist resist
    pushing = np.array([0, 1, 1, 0, 0, 0, 0, -1, -1], float)
    energy = np.array([0, 1, 2, 2, 2, 2.1, 2.1, 1.5, 1.0])
    labels, deltas = dg.pulse_windows(energy, pushing)
    assert labels.tolist() == [1.0, 0.0, 0.0, -1.0]
    assert deltas == pytest.approx([2.0, 0.0, 0.1, -1.1])


def test_roc_auc_on_known_samples():
    assert dg.roc_auc(np.array([2.0, 3.0]), np.array([0.0, 1.0])) == 1.0
    assert dg.roc_auc(np.array([0.0, 1.0]), np.array([2.0, 3.0])) == 0.0
    assert dg.roc_auc(np.array([1.0, 1.0]), np.array([1.0])) == 0.5
    assert dg.roc_auc(np.array([]), np.array([1.0])) is None


def test_the_reduced_envs_intent_is_observable():
    res = dg.intent_observability("paper_strong", episodes=1, seed=0, window="pulse")
    for split in ("train", "test"):
        r = res["splits"][split]
        assert r["windows"]["push"] > 0 and r["windows"]["resist"] > 0 and r["windows"]["relax"] > 0
        assert r["auc_push_vs_relax"] == 1.0 and r["auc_resist_vs_relax"] == 1.0
        assert r["meets_target"] is True  # AUC 1.0 >= the 0.9 target
        assert r["auc_push_vs_relax_true_energy"] == 1.0  # no estimator: the observed E is the true one


def test_alignment_sweeps_27_policies_on_both_splits():
    res = dg.reward_alignment("paper_strong", episodes=1, seed=0)
    for split in ("train", "test"):
        r = res["splits"][split]
        assert len(r["policies"]) == 27 and -1.0 <= r["spearman"] <= 1.0
        scores = {p["policy"]: p["score"] for p in r["policies"]}
        assert r["best_score"] == max(scores.values()) and scores[r["best_by_score"]] == r["best_score"]


def test_the_reduced_weak_reward_ranks_the_sweep_like_the_score():
    """Weak v1's calibration claim (tasks/paper/weak.json): with interaction following the reward
    orders the 27-policy sweep as the score does, Spearman >= 0.8 on both splits (under eq. 11-13
    alone 0.73 / 0.75 with the default 2 episodes)."""
    res = dg.reward_alignment("paper_weak", episodes=1, seed=0)
    assert all(res["splits"][s]["spearman"] >= 0.8 for s in ("train", "test")), res["splits"]
    assert all(res["splits"][s]["meets_target"] is True for s in ("train", "test"))


def test_the_target_verdict_follows_the_number():
    assert dg._at_least(0.8, dg.ALIGNMENT_SPEARMAN_TARGET) is True
    assert dg._at_least(0.79, dg.ALIGNMENT_SPEARMAN_TARGET) is False
    assert dg._at_least(None, dg.INTENT_AUC_TARGET) is None  # nothing to judge (a user who never relaxes)
    res = dg.reward_alignment("paper_strong", episodes=1, seed=0)
    for r in res["splits"].values():
        assert r["meets_target"] == (r["spearman"] >= dg.ALIGNMENT_SPEARMAN_TARGET)


def test_the_residual_family_is_the_acpg_and_offsets_around_it():
    res = dg.reward_alignment("paper_strong", episodes=1, seed=0, family="residual")
    rows = {p["policy"]: p for p in res["splits"]["test"]["policies"]}
    assert len(rows) == 11 and {"acpg-25J", "acpg+0J", "acpg+25J"} <= set(rows)
    env = dg.make_env("paper_strong", "test")
    acpg = dg._episode(env, dg._gain_policy(env, 1.0), dg._seeds(0, 1)[0])
    assert rows["acpg+0J"]["return"] == acpg["return"] and rows["acpg+0J"]["score"] == acpg["score"]
    assert rows["acpg+25J"]["return"] != acpg["return"]
    with pytest.raises(ValueError, match="family"):
        dg.reward_alignment("paper_strong", family="gains")


def test_onset_windows_start_at_each_pulse_and_relax_only_where_quiet():
    pushing = np.array([0] + [0] * 12 + [1, 1] + [0] * 12 + [-1] + [0] * 20, float)
    energy = np.cumsum(np.where(pushing > 0, 1.0, np.where(pushing < 0, -1.0, 0.0)))
    labels, deltas = dg.onset_windows(energy, pushing, 4)
    assert labels.tolist().count(1.0) == 1 and labels.tolist().count(-1.0) == 1
    assert deltas[labels == 1.0] == pytest.approx([2.0]) and deltas[labels == -1.0] == pytest.approx([-1.0])
    assert np.all(deltas[labels == 0.0] == 0.0) and (labels == 0.0).sum() >= 3


def test_cycle_windows_label_by_the_last_gait_cycle_and_cancel_a_periodic_exchange():
    # ω = 2π/1 s, so one cycle is 10 agent steps of 0.1 s; a relaxed user's E oscillates with the gait
    # and a push adds 1 J per step from step 40 on
    n = 80
    k = np.arange(n)
    omega = np.full(n, 2 * np.pi)
    pushing = np.where(k >= 40, 1.0, 0.0)
    energy = 3.0 * np.sin(2 * np.pi * k / 10) + np.where(k >= 40, k - 39.0, 0.0)
    labels, feats, at = dg.cycle_windows(energy, omega, pushing)
    relax, push = feats[labels == 0], feats[labels == 1]
    assert np.allclose(relax, 0.0, atol=1e-9)  # the oscillation cancels over exactly one cycle
    assert np.allclose(push[at[labels == 1] >= 50], 10.0)  # ten steps of pushing, 1 J each
    assert not np.any(labels == -1) and at.min() >= 11
    # a fixed window shorter than the cycle does not cancel it
    assert np.ptp(energy[15:40] - energy[12:37]) > 1.0


def test_youden_threshold_separates_interaction_from_relaxing():
    eps, j = dg.youden_threshold(np.array([3.0, -4.0, 5.0]), np.array([0.5, -1.0, 2.0]))
    assert 2.0 <= eps < 3.0 and j == 1.0
    assert dg.youden_threshold(np.array([]), np.array([1.0])) == (None, None)


def test_the_shipped_detector_sees_the_weak_users_pushes():
    """weak_muscle's calibration (one-cycle detector, its ε_E): the target AUC ≥ 0.9 holds on the
    training split."""
    res = dg.intent_observability("weak_muscle", episodes=1, seed=0)
    r = res["splits"]["train"]
    assert r["auc_push_vs_relax"] >= 0.9 and r["detector"]["auc_push_vs_relax"] >= 0.9
    assert r["detector"]["detection_rate"]["push"] > 0.8 and r["detector"]["false_alarm_rate"] < 0.1
