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


@pytest.mark.slow
def test_the_reduced_envs_intent_is_observable():
    res = dg.intent_observability("paper_strong", episodes=1, seed=0, window="pulse")
    for split in ("train", "test"):
        r = res["splits"][split]
        assert r["windows"]["push"] > 0 and r["windows"]["resist"] > 0 and r["windows"]["relax"] > 0
        assert r["auc_push_vs_relax"] == 1.0 and r["auc_resist_vs_relax"] == 1.0
        assert r["meets_target"] is True  # AUC 1.0 >= the 0.9 target
        assert r["auc_push_vs_relax_true_energy"] == 1.0  # no estimator: the observed E is the true one


@pytest.mark.slow
def test_alignment_sweeps_27_policies_on_both_splits():
    res = dg.reward_alignment("paper_strong", episodes=1, seed=0)
    for split in ("train", "test"):
        r = res["splits"][split]
        assert len(r["policies"]) == 27 and -1.0 <= r["spearman"] <= 1.0
        scores = {p["policy"]: p["score"] for p in r["policies"]}
        assert r["best_score"] == max(scores.values()) and scores[r["best_by_score"]] == r["best_score"]


@pytest.mark.slow
def test_the_reduced_weak_reward_ranks_the_sweep_about_like_the_score():
    """Weak v1's calibration (tasks/paper/weak.json) was made under score version 1, where the reward
    with interaction following ranked the 27-policy sweep as the score did (Spearman >= 0.8 on both
    splits). Under score version 2, measured here with one episode per policy: 0.767 train, 0.806
    test — the training split below the 0.8 target, reported as missed."""
    res = dg.reward_alignment("paper_weak", episodes=1, seed=0)
    rho = {s: res["splits"][s]["spearman"] for s in ("train", "test")}
    assert rho == pytest.approx({"train": 0.767, "test": 0.806}, abs=0.001), rho
    assert res["splits"]["train"]["meets_target"] is False and res["splits"]["test"]["meets_target"] is True


@pytest.mark.slow
def test_the_target_verdict_follows_the_number():
    assert dg._at_least(0.8, dg.ALIGNMENT_SPEARMAN_TARGET) is True
    assert dg._at_least(0.79, dg.ALIGNMENT_SPEARMAN_TARGET) is False
    assert dg._at_least(None, dg.INTENT_AUC_TARGET) is None  # nothing to judge (a user who never relaxes)
    res = dg.reward_alignment("paper_strong", episodes=1, seed=0)
    for r in res["splits"].values():
        assert r["meets_target"] == (r["spearman"] >= dg.ALIGNMENT_SPEARMAN_TARGET)


@pytest.mark.slow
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


@pytest.mark.slow
def test_the_shipped_detector_sees_the_weak_users_pushes():
    """weak_muscle's calibration (one-cycle detector, its ε_E): the target AUC ≥ 0.9 holds on the
    training split."""
    res = dg.intent_observability("weak_muscle", episodes=1, seed=0)
    r = res["splits"]["train"]
    assert r["auc_push_vs_relax"] >= 0.9 and r["detector"]["auc_push_vs_relax"] >= 0.9
    assert r["detector"]["detection_rate"]["push"] > 0.8 and r["detector"]["false_alarm_rate"] < 0.1


@pytest.mark.slow
def test_the_heldout_family_and_the_rewards_regret():
    """The held-out family (no reward constant was chosen on it) on the reduced env: its fixed
    policies (the blind probes need a physics task), each split's Spearman and the regret, the score
    lost by following the reward's favourite."""
    res = dg.reward_alignment("paper_strong", episodes=1, seed=0, family="heldout")
    for r in res["splits"].values():
        names = [p["policy"] for p in r["policies"]]
        assert len(names) == 21 == len(set(names)) and "ACPG delayed 2s" in names
        scores = {p["policy"]: p["score"] for p in r["policies"]}
        assert r["regret"] == pytest.approx(r["best_score"] - scores[r["best_by_return"]]) and r["regret"] >= 0


def test_learned_checkpoints_are_frozen_copies_along_one_run():
    from baselines.td3 import TD3Agent
    from exo_hri_bench.envs.paper import PaperEnv

    frozen = []
    TD3Agent(learning_starts=10, batch_size=16).train(
        lambda: PaperEnv("strong"), 120, 0, checkpoints=(0, 60, 120), on_checkpoint=lambda n, a: frozen.append((n, a)))
    assert [n for n, _ in frozen] == [0, 60, 120]
    obs = np.array([5.0, 2.0, 1.6, 1.55], np.float32)
    acts = [float(a.act(obs, {})[0]) for _, a in frozen]
    assert acts[0] == pytest.approx(5.0 / 250.0, abs=1e-6)  # the residual starts at the ACPG (E_eff = E)
    assert acts[2] != acts[0]  # and learned since
    with pytest.raises(ValueError, match="learned family"):
        dg.reward_alignment("paper_strong", family="learned")


@pytest.mark.slow
def test_the_personalization_gap_compares_each_user_with_the_population(monkeypatch):
    monkeypatch.setitem(dg.GAP_FAMILIES, "gain", (0.3, 3.0))
    res = dg.personalization_gap("cohort", episodes=1, seed=0, family="gain")
    assert len(res["users"]) == 8 and res["population_best"] in (0.3, 3.0)
    assert all(u["gap"] >= 0 and u["own_best_score"] >= u["population_rule_score"] for u in res["users"])
    assert res["mean_gap"] == pytest.approx(np.mean([u["gap"] for u in res["users"]]))
    with pytest.raises(ValueError, match="held-out users"):
        dg.personalization_gap("weak_muscle")
