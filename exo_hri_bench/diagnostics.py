"""Two diagnostics of a task's design, for whoever calibrates its reward and its user.

* :func:`intent_observability` — does what the agent observes carry the user's intent? Episodes of
  fixed policies are cut into the user's pulse windows (maximal runs of agent steps in which the user
  assists, +1, or resists, −1) and relax windows of the same length; each window's feature is the
  change of the *observed* interaction energy E over it. The ROC AUC of that feature for push vs
  relax (and of its negative for resist vs relax) says how well the agent could tell them apart from
  its own observation: 0.5 is chance, 1 is perfect (push vs resist too, for users who never
  relax). The same AUC of the *true* interaction energy
  (the physics tasks' ground truth; the reduced env has no estimator) separates what the estimator
  loses from what the device's own motion of the user's limbs buries.
* :func:`reward_alignment` — does the reward rank policies as the leaderboard's score does? A fixed
  sweep of non-learning policies (gains E_eff = k·E on a log grid and constants E_eff = c whose
  steady state spans the schedules' frequencies) is run on each split; the Spearman rank correlation
  between the policies' mean return and mean score is reported per split.

Both use only the tasks' public envs and fixed, documented policies; every episode seed derives
from one seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats

from exo_hri_bench.metrics import score_of

#: The reduced tasks (the paper's scenarios) by the name these diagnostics give them.
PAPER_TASKS = {"paper_weak": "weak", "paper_strong": "strong"}
#: The alignment sweep: 14 gains on a log grid and 13 constants 0.133 rad/s apart (27 policies).
SWEEP_GAINS = tuple(float(k) for k in np.geomspace(0.01, 100.0, 14))
SWEEP_FREQUENCIES_RAD_S = tuple(float(w) for w in np.linspace(1.0, 2.6, 13))
#: The intent sweep: the ACPG (E_eff = E), constants holding the gait at three frequencies, and a
#: policy that holds it at the hidden ω_d (so every user, the weakest too, relaxes in its band).
INTENT_FREQUENCIES_RAD_S = (1.5, 1.9, 2.3)


def make_env(task: str, split: str):
    """The Gymnasium env of ``task`` (a physics task name or ``paper_weak`` / ``paper_strong``) on ``split``."""
    if task in PAPER_TASKS:
        from exo_hri_bench.envs.paper import PaperEnv

        return PaperEnv(PAPER_TASKS[task], schedule=split)
    from exo_hri_bench.envs.indego import IndegoEnv

    return IndegoEnv(task, split=split)


def _gain_policy(env, k: float):
    from baselines.base import ActionMap

    amap = ActionMap.of(env)
    return lambda obs, info: amap.for_gain(k, float(obs[0]))


def _constant_policy(env, omega: float):
    from baselines.base import ActionMap

    action = ActionMap.of(env).for_energy(env.unwrapped.energy_for_frequency(omega))
    return lambda obs, info: action


def _desired_policy(env):
    """E_eff whose steady state is the hidden ω_d (a diagnostic's privilege, not an agent's)."""
    from baselines.base import ActionMap

    amap, base = ActionMap.of(env), env.unwrapped
    return lambda obs, info: amap.for_energy(base.energy_for_frequency(info["omega_desired"]))


def _episode(env, policy, seed: int) -> dict[str, Any]:
    obs, info = env.reset(seed=seed)
    energy, pushing, total, done = [float(obs[0])], [0.0], 0.0, False
    true = [float(info.get("energy_true", obs[0]))]
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        energy.append(float(obs[0]))
        true.append(float(info.get("energy_true", obs[0])))
        pushing.append(float(info["user_pushing"]))
        total += reward
        done = terminated or truncated
    return {"energy": np.array(energy), "energy_true": np.array(true), "pushing": np.array(pushing), "return": total,
            "score": score_of(info["episode_metrics"])}


def pulse_windows(energy: np.ndarray, pushing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Windows of one episode: (label, ΔE) per window. ``energy[k]`` is the observation after step k
    (k = 0 the reset), ``pushing[k]`` the user's action in step k (+1, −1, 0). A pulse window is a
    maximal run of one non-zero action; relax runs are cut into windows of the pulses' median length."""
    runs, k, n = [], 1, len(pushing)
    while k < n:
        j = k
        while j + 1 < n and pushing[j + 1] == pushing[k]:
            j += 1
        runs.append((k, j, pushing[k]))
        k = j + 1
    lengths = [j - i + 1 for i, j, p in runs if p != 0]
    size = int(np.median(lengths)) if lengths else 2
    labels, deltas = [], []
    for i, j, p in runs:
        if p != 0:
            labels.append(p)
            deltas.append(energy[j] - energy[i - 1])
        else:
            for start in range(i, j - size + 2, size):
                labels.append(0.0)
                deltas.append(energy[start + size - 1] - energy[start - 1])
    return np.array(labels), np.array(deltas)


def onset_windows(energy: np.ndarray, pushing: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows of ``steps`` agent steps: one from each pulse's onset (labelled by its sign), and relax
    windows at multiples of ``steps`` with no pulse from half a second before them to their end; the
    feature is the observed ΔE over the window. Longer windows let the energy the cuffs exchange within
    a gait cycle average out."""
    labels, deltas, n = [], [], len(pushing)
    for k in range(1, n - steps):
        onset = pushing[k] != 0 and pushing[k - 1] == 0
        quiet = k % steps == 0 and not np.any(pushing[max(1, k - 5): k + steps])
        if onset or quiet:
            labels.append(pushing[k] if onset else 0.0)
            deltas.append(energy[k + steps - 1] - energy[k - 1])
    return np.array(labels), np.array(deltas)


def roc_auc(positive: np.ndarray, negative: np.ndarray) -> float | None:
    """P(a positive's value > a negative's), ties counted half (the Mann–Whitney statistic)."""
    if len(positive) == 0 or len(negative) == 0:
        return None
    u = stats.mannwhitneyu(positive, negative, alternative="two-sided").statistic
    return float(u / (len(positive) * len(negative)))


def _seeds(seed: int, n: int) -> list[int]:
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n)]


def intent_observability(task: str, episodes: int = 2, seed: int = 0, window_steps: int | None = None
                         ) -> dict[str, Any]:
    """Per split: window counts and the ROC AUC of ΔE (observed, and true) for push vs relax and resist
    vs relax, over ``episodes`` episodes of each intent-sweep policy. Windows are the pulses themselves
    (:func:`pulse_windows`), or ``window_steps`` agent steps from each onset (:func:`onset_windows`)."""
    def cut(energy, pushing):
        return pulse_windows(energy, pushing) if window_steps is None else onset_windows(energy, pushing,
                                                                                          window_steps)

    out: dict[str, Any] = {"task": task, "episodes_per_policy": episodes, "seed": seed,
                           "window_steps": window_steps,
                           "policies": ["acpg", *[f"constant@{w:g}rad/s" for w in INTENT_FREQUENCIES_RAD_S],
                                        "at_desired_frequency"],
                           "splits": {}}
    for split in ("train", "test"):
        env = make_env(task, split)
        policies = [_gain_policy(env, 1.0), *[_constant_policy(env, w) for w in INTENT_FREQUENCIES_RAD_S],
                    _desired_policy(env)]
        labels, deltas, true_deltas = [], [], []
        for i, policy in enumerate(policies):
            for s in _seeds(seed + 1000 * i, episodes):
                ep = _episode(env, policy, s)
                lab, d = cut(ep["energy"], ep["pushing"])
                labels.append(lab)
                deltas.append(d)
                true_deltas.append(cut(ep["energy_true"], ep["pushing"])[1])
        env.close()
        lab, d, dt = np.concatenate(labels), np.concatenate(deltas), np.concatenate(true_deltas)
        push, resist, relax = d[lab > 0], d[lab < 0], d[lab == 0]
        out["splits"][split] = {
            "windows": {"push": int(len(push)), "resist": int(len(resist)), "relax": int(len(relax))},
            "auc_push_vs_relax": roc_auc(push, relax), "auc_resist_vs_relax": roc_auc(-resist, -relax),
            "auc_push_vs_resist": roc_auc(push, resist),
            "auc_push_vs_relax_true_energy": roc_auc(dt[lab > 0], dt[lab == 0]),
            "auc_resist_vs_relax_true_energy": roc_auc(-dt[lab < 0], -dt[lab == 0]),
            "median_delta_e_j": {"push": _median(push), "resist": _median(resist), "relax": _median(relax)},
            "relax_delta_e_iqr_j": _iqr(relax),
        }
    return out


def reward_alignment(task: str, episodes: int = 2, seed: int = 0) -> dict[str, Any]:
    """Per split: the sweep's mean return and score per policy, and Spearman(return, score)."""
    out: dict[str, Any] = {"task": task, "episodes_per_policy": episodes, "seed": seed, "splits": {}}
    names = [f"gain@{k:.3g}" for k in SWEEP_GAINS] + [f"constant@{w:.3g}rad/s" for w in SWEEP_FREQUENCIES_RAD_S]
    for split in ("train", "test"):
        env = make_env(task, split)
        policies = [_gain_policy(env, k) for k in SWEEP_GAINS] + [_constant_policy(env, w)
                                                                   for w in SWEEP_FREQUENCIES_RAD_S]
        seeds = _seeds(seed, episodes)  # every policy meets the same episodes
        rows = []
        for name, policy in zip(names, policies, strict=True):
            eps = [_episode(env, policy, s) for s in seeds]
            rows.append({"policy": name, "return": float(np.mean([e["return"] for e in eps])),
                         "score": float(np.mean([e["score"] for e in eps]))})
        env.close()
        ret, score = np.array([r["return"] for r in rows]), np.array([r["score"] for r in rows])
        rho = stats.spearmanr(ret, score).statistic if np.ptp(ret) > 0 and np.ptp(score) > 0 else float("nan")
        best_return, best_score = rows[int(np.argmax(ret))], rows[int(np.argmax(score))]
        out["splits"][split] = {"spearman": None if np.isnan(rho) else float(rho), "policies": rows,
                                "best_by_return": best_return["policy"], "best_by_score": best_score["policy"],
                                "score_of_best_by_return": best_return["score"], "best_score": best_score["score"]}
    return out


def _median(x: np.ndarray) -> float | None:
    return float(np.median(x)) if len(x) else None


def _iqr(x: np.ndarray) -> float | None:
    return float(np.subtract(*np.percentile(x, [75, 25]))) if len(x) else None
