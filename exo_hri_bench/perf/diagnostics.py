"""Two diagnostics of a task's design, for whoever calibrates its reward and its user.

* :func:`intent_observability` — does what the agent observes carry the user's intent? Episodes of
  fixed policies are cut into windows of one gait cycle ending at each agent step (the default,
  :func:`cycle_windows`: labelled push, resist or relax by what the user did within it), or into the
  user's pulses themselves, or into windows of a fixed length from each pulse's onset; each window's
  feature is the change of the *observed* interaction energy E over it (from the agent's own
  observation stream: E and ω). The ROC AUC of that feature for push vs
  relax (and of its negative for resist vs relax) says how well the agent could tell them apart from
  its own observation: 0.5 is chance, 1 is perfect (push vs resist too, for users who never
  relax). The same AUC of the *true* interaction energy
  (the physics tasks' ground truth; the reduced env has no estimator) separates what the estimator
  loses from what the device's own motion of the user's limbs buries.
* :func:`reward_alignment` — does the reward rank policies as the leaderboard's score does? A fixed
  sweep of non-learning policies (gains E_eff = k·E on a log grid and constants E_eff = c whose
  steady state spans the schedules' frequencies) is run on each split; the Spearman rank correlation
  between the policies' mean return and mean score is reported per split. ``family="residual"``
  sweeps the neighbourhood the residual learners search instead: E_eff = E + c for offsets c of
  at most the learners' correction (±25 J), the ACPG at c = 0. A reward that ranks the wide sweep
  like the score can still point the wrong way here, which is what a learner starting at the ACPG
  follows.

Both use only the tasks' public envs and fixed, documented policies; every episode seed derives
from one seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from exo_hri_bench.control.runner import run_episode
from exo_hri_bench.icpg.metrics import score_of

#: Issue #17's targets, which each split's result reports as met or not: intent observable (ROC AUC
#: of push vs relax from the observed E) and a reward that ranks like the score (Spearman).
INTENT_AUC_TARGET = 0.9
ALIGNMENT_SPEARMAN_TARGET = 0.8
#: The reduced tasks (the paper's scenarios) by the name these diagnostics give them.
PAPER_TASKS = {"paper_weak": "weak", "paper_strong": "strong"}
#: The alignment sweep: 14 gains on a log grid and 13 constants 0.133 rad/s apart (27 policies).
SWEEP_GAINS = tuple(float(k) for k in np.geomspace(0.01, 100.0, 14))
SWEEP_FREQUENCIES_RAD_S = tuple(float(w) for w in np.linspace(1.0, 2.6, 13))
#: The residual family: this many offsets E_eff = E + c around the ACPG, evenly over the learners'
#: correction (±``baselines.sb3_agents.RESIDUAL_J``).
RESIDUAL_OFFSETS = 11
#: Sweep families of :func:`reward_alignment`. What each was used for: ``sweep`` chose the reward
#: constants of weak_muscle v2 and strong_muscle v2 (their training split; docs/calibration.md) and
#: nothing else; ``residual`` chose nothing; ``heldout`` and ``learned`` were written after every
#: reward constant was fixed and chose nothing. ε_E of every task came from ``bench intent`` (Youden J
#: on the training split), not from any family; population's constants are cohort's, unchanged.
ALIGNMENT_FAMILIES = ("sweep", "residual", "heldout", "learned")
#: The learned family: TD3 as the board runs it (a residual around the ACPG), these training seeds,
#: each policy evaluated at these training steps (0: the ACPG it starts from).
LEARNED_SEEDS = (0, 1)
LEARNED_CHECKPOINTS = (0, 300, 600, 900, 1200, 1500)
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


def _offset_policy(env, offset_j: float):
    from baselines.base import ActionMap

    amap = ActionMap.of(env)
    return lambda obs, info: amap.for_energy(float(obs[0]) + offset_j)


def _constant_policy(env, omega: float):
    from baselines.base import ActionMap

    action = ActionMap.of(env).for_energy(env.unwrapped.energy_for_frequency(omega))
    return lambda obs, info: action


def _desired_policy(env):
    """E_eff whose steady state is the hidden ω_d (a diagnostic's privilege, not an agent's)."""
    from baselines.base import ActionMap

    amap, base = ActionMap.of(env), env.unwrapped
    return lambda obs, info: amap.for_energy(base.energy_for_frequency(info["omega_desired"]))


class _Series:
    """An observer of E, ω (the observation's), true E, the user's action and the detector's jump per
    agent step, the reset's first (its action and jump 0)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float, float, float]] = []

    def on_reset(self, obs, info) -> None:
        self.rows = [(float(obs[0]), float(obs[2]), float(info.get("energy_true", obs[0])), 0.0, 0.0)]

    def on_step(self, obs, reward, info) -> None:
        self.rows.append((float(obs[0]), float(obs[2]), float(info.get("energy_true", obs[0])),
                          float(info["user_pushing"]), float(info["energy_jump"])))


def _episode(env, policy, seed: int, options: dict | None = None) -> dict[str, Any]:
    series = _Series()
    result = run_episode(env, policy, seed, options, observers=[series])
    energy, omega, true, pushing, jump = (np.array(c) for c in zip(*series.rows, strict=True))
    return {"energy": energy, "energy_true": true, "omega": omega, "pushing": pushing, "jump": jump,
            "return": result.total_reward, "score": score_of(result.info["episode_metrics"])}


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


def cycle_windows(energy: np.ndarray, omega: np.ndarray, pushing: np.ndarray, dt: float = 0.1
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windows of one gait cycle ending at each agent step k (once a cycle has passed): the label is
    +1 if the user pushed and never resisted within it, −1 the reverse, 0 if the user did nothing
    from half a second before it to its end (mixed windows are left out); the feature is
    E(k) − E(k − 2π/ω(k)), interpolated between the agent's samples ``dt`` apart. Returns
    (labels, features, the steps k): ``energy[k]``/``omega[k]`` observed after step k, ``pushing[k]``
    the user's action in step k. Over one cycle the energy a relaxed user's limbs trade with the exo
    within the cycle cancels (energy.StepDetector)."""
    labels, at = [], []
    for k in range(1, len(energy)):
        lag = 2 * np.pi / max(float(omega[k]), 1e-6) / dt
        n = int(np.ceil(lag))
        if n > k - 1:
            continue
        window = pushing[k - n + 1: k + 1]
        pushed, resisted = bool(np.any(window > 0)), bool(np.any(window < 0))
        if pushed != resisted:
            label = 1.0 if pushed else -1.0
        elif not pushed and not np.any(pushing[max(1, k - n - 4): k + 1]):
            label = 0.0
        else:
            continue
        labels.append(label)
        at.append(k)
    at = np.array(at, dtype=int)
    return np.array(labels), cycle_change(energy, omega, at, dt), at


def cycle_change(energy: np.ndarray, omega: np.ndarray, steps: np.ndarray, dt: float = 0.1) -> np.ndarray:
    """E(k) − E(k − 2π/ω(k)) at each agent step k of ``steps``, interpolated between samples ``dt`` apart."""
    lag = 2 * np.pi / np.maximum(np.asarray(omega, float)[steps], 1e-6) / dt
    return energy[steps] - np.interp(steps - lag, np.arange(len(energy), dtype=float), energy)


def youden_threshold(active: np.ndarray, relax: np.ndarray) -> tuple[float | None, float | None]:
    """The threshold ε on |x| that best separates ``active`` from ``relax`` windows (Youden's J =
    detection rate − false-alarm rate, maximal; candidates at 0.1 resolution) and that J."""
    a, r = np.abs(np.asarray(active, float)), np.abs(np.asarray(relax, float))
    if not len(a) or not len(r):
        return None, None
    candidates = np.unique(np.round(np.concatenate([a, r]), 1))
    j = [float(np.mean(a > t) - np.mean(r > t)) for t in candidates]
    best = int(np.argmax(j))
    return float(candidates[best]), j[best]


def roc_auc(positive: np.ndarray, negative: np.ndarray) -> float | None:
    """P(a positive's value > a negative's), ties counted half (the Mann–Whitney statistic)."""
    if len(positive) == 0 or len(negative) == 0:
        return None
    from scipy import stats

    u = stats.mannwhitneyu(positive, negative, alternative="two-sided").statistic
    return float(u / (len(positive) * len(negative)))


def _seeds(seed: int, n: int) -> list[int]:
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n)]


def intent_observability(task: str, episodes: int = 2, seed: int = 0, window: str | int = "cycle"
                         ) -> dict[str, Any]:
    """Per split: window counts and the ROC AUC of ΔE (observed, and true) for push vs relax and resist
    vs relax, over ``episodes`` episodes of each intent-sweep policy. ``window`` is ``"cycle"`` (one
    gait cycle ending at each agent step, :func:`cycle_windows`), ``"pulse"`` (the pulses themselves,
    :func:`pulse_windows`) or a number of agent steps from each onset (:func:`onset_windows`). With
    cycle windows the reward's own detector is measured too: the AUC of its E(t) − E(t − τ_E) at the
    same steps, its detection and false-alarm rates at the task's ε_E, and the ε_E that would best
    separate interaction from relaxing on this split (Youden's J)."""
    if window not in ("cycle", "pulse") and not (isinstance(window, int) and window >= 1):
        raise ValueError(f"window must be 'cycle', 'pulse' or a positive number of steps (got {window!r})")

    def cut(energy, ep):
        if window == "cycle":  # the windows depend on ω and the user only: cut once, read each energy
            labels, _, steps = ep["cycle"]
            return labels, cycle_change(energy, ep["omega"], steps)
        if window == "pulse":
            return pulse_windows(energy, ep["pushing"])
        return onset_windows(energy, ep["pushing"], window)

    out: dict[str, Any] = {"task": task, "episodes_per_policy": episodes, "seed": seed, "window": window,
                           "policies": ["acpg", *[f"constant@{w:g}rad/s" for w in INTENT_FREQUENCIES_RAD_S],
                                        "at_desired_frequency"],
                           "splits": {}}
    for split in ("train", "test"):
        env = make_env(task, split)
        threshold = env.unwrapped.reward_config.jump_threshold_j
        policies = [_gain_policy(env, 1.0), *[_constant_policy(env, w) for w in INTENT_FREQUENCIES_RAD_S],
                    _desired_policy(env)]
        labels, deltas, true_deltas, jumps = [], [], [], []
        for i, policy in enumerate(policies):
            for s in _seeds(seed + 1000 * i, episodes):
                ep = _episode(env, policy, s)
                if window == "cycle":
                    ep["cycle"] = cycle_windows(ep["energy"], ep["omega"], ep["pushing"])
                lab, d = cut(ep["energy"], ep)
                labels.append(lab)
                deltas.append(d)
                true_deltas.append(cut(ep["energy_true"], ep)[1])
                if window == "cycle":
                    jumps.append(ep["jump"][ep["cycle"][2]])
        env.close()
        lab, d, dt = np.concatenate(labels), np.concatenate(deltas), np.concatenate(true_deltas)
        push, resist, relax = d[lab > 0], d[lab < 0], d[lab == 0]
        r = {
            "windows": {"push": int(len(push)), "resist": int(len(resist)), "relax": int(len(relax))},
            "auc_push_vs_relax": roc_auc(push, relax), "auc_resist_vs_relax": roc_auc(-resist, -relax),
            "auc_push_vs_resist": roc_auc(push, resist),
            "auc_push_vs_relax_true_energy": roc_auc(dt[lab > 0], dt[lab == 0]),
            "auc_resist_vs_relax_true_energy": roc_auc(-dt[lab < 0], -dt[lab == 0]),
            "median_delta_e_j": {"push": _median(push), "resist": _median(resist), "relax": _median(relax)},
            "relax_delta_e_iqr_j": _iqr(relax),
        }
        r["meets_target"] = _at_least(r["auc_push_vs_relax"], INTENT_AUC_TARGET)
        if window == "cycle":
            j = np.concatenate(jumps)
            eps, youden = youden_threshold(j[lab != 0], j[lab == 0])
            r["detector"] = {
                "threshold_j": threshold,
                "auc_push_vs_relax": roc_auc(j[lab > 0], j[lab == 0]),
                "auc_resist_vs_relax": roc_auc(-j[lab < 0], -j[lab == 0]),
                "detection_rate": {"push": _rate(j[lab > 0], threshold), "resist": _rate(j[lab < 0], threshold)},
                "false_alarm_rate": _rate(j[lab == 0], threshold),
                "relax_abs_jump_q95_j": _quantile(np.abs(j[lab == 0]), 95),
                "youden_threshold_j": eps, "youden_j": youden,
            }
        out["splits"][split] = r
    return out


class _Stateful:
    """A policy with memory across the steps of an episode, restarted when the episode clock reads 0."""

    def __init__(self, step):
        self._step, self._state = step, {}

    def __call__(self, obs, info):
        if float(info.get("time_s", 1.0)) == 0.0:
            self._state = {}
        return self._step(obs, info, self._state)


def _heldout_policies(env, seed: int) -> list[tuple[str, Any]]:
    """Fixed policies from families no reward constant was chosen on (24): affine in E, bang-bang on
    the change of E, the ACPG delayed, policies that read ω − ω_avg or E_avg, saturating maps of E,
    square waves of the gait, the noisy ACPG, and the board's blind probes (open-loop schedule,
    constant, random), each tuned or seeded from ``seed``."""
    from baselines.base import ActionMap

    amap, base = ActionMap.of(env), env.unwrapped
    e_for = base.energy_for_frequency
    out: list[tuple[str, Any]] = []
    for a, c in ((0.3, 60.0), (0.5, 30.0), (2.0, -20.0), (3.0, 0.0), (5.0, 10.0)):
        out.append((f"affine {a:g}E{c:+g}J", lambda o, i, a=a, c=c: amap.for_energy(a * float(o[0]) + c)))

    def bang(step_j):
        def step(o, i, st):
            e = float(o[0])
            d = e - st.get("last", e)
            st["last"], st["eff"] = e, st.get("eff", e) + (step_j if d > 1.0 else -step_j if d < -1.0 else 0.0)
            return amap.for_energy(st["eff"])
        return step

    out += [(f"bang-bang {s:g}J/step", _Stateful(bang(s))) for s in (2.0, 5.0)]

    def delayed(steps):
        def step(o, i, st):
            h = st.setdefault("h", [])
            h.append(float(o[0]))
            return amap.for_energy(h[max(0, len(h) - 1 - steps)])
        return step

    out += [(f"ACPG delayed {d / 10:g}s", _Stateful(delayed(d))) for d in (5, 20, 50)]
    out += [(f"E{k:+g}(ω−ω_avg)", lambda o, i, k=k: amap.for_energy(float(o[0]) + k * (float(o[2]) - float(o[3]))))
            for k in (-100.0, 100.0)]
    out.append(("E at ω_avg + E", lambda o, i: amap.for_energy(e_for(float(o[3])) + float(o[0]))))
    out.append(("2E − E_avg", lambda o, i: amap.for_energy(2 * float(o[0]) - float(o[1]))))
    out.append(("E_avg", lambda o, i: amap.for_energy(float(o[1]))))
    out.append(("60·tanh(E/20)", lambda o, i: amap.for_energy(60.0 * np.tanh(float(o[0]) / 20.0))))
    out.append(("10·sign(E)√|E|",
                lambda o, i: amap.for_energy(10.0 * np.sign(float(o[0])) * np.sqrt(abs(float(o[0]))))))
    for period in (4.0, 10.0):
        out.append((f"square 1.4/2.2 rad/s, {period:g} s",
                    lambda o, i, p=period: amap.for_energy(e_for(1.4 if (float(i["time_s"]) % p) < p / 2 else 2.2))))
    for sigma in (10.0, 40.0):
        rng = np.random.default_rng([seed, int(sigma)])
        out.append((f"ACPG + N(0, {sigma:g} J)",
                    lambda o, i, r=rng, sd=sigma: amap.for_energy(float(o[0]) + sd * float(r.standard_normal()))))
    if hasattr(base, "task_spec"):  # the blind probes need a physics task's definition or training env
        from baselines.registry import make_agent

        for name in ("open_loop", "constant", "random"):
            agent = make_agent(name)
            agent.train(lambda: make_env(base.task_spec.name, "train"), 0, seed)
            out.append((name, agent.act))
    return out


def _learned_policies(task: str, seed: int) -> list[tuple[str, Any]]:
    """TD3 as the board trains it, :data:`LEARNED_SEEDS` (offset by ``seed``), a frozen copy of its
    policy at each of :data:`LEARNED_CHECKPOINTS`."""
    from baselines.td3 import TD3Agent

    out: list[tuple[str, Any]] = []
    for s in LEARNED_SEEDS:
        frozen: list[tuple[int, Any]] = []
        TD3Agent().train(lambda: make_env(task, "train"), max(LEARNED_CHECKPOINTS), seed + s,
                         checkpoints=LEARNED_CHECKPOINTS, on_checkpoint=lambda n, a, keep=frozen: keep.append((n, a)))
        out += [(f"td3 seed {seed + s} @ {n} steps", a.act) for n, a in frozen]
    return out


def _alignment_policies(env, family: str, task: str = "", seed: int = 0) -> list[tuple[str, Any]]:
    """(name, policy) of an alignment family on ``env``."""
    if family == "residual":
        from baselines.sb3_agents import RESIDUAL_J

        return [(f"acpg{c:+.0f}J", _offset_policy(env, float(c)))
                for c in np.linspace(-RESIDUAL_J, RESIDUAL_J, RESIDUAL_OFFSETS)]
    if family == "heldout":
        return _heldout_policies(env, seed)
    if family == "learned":
        return _learned_policies(task, seed)
    return ([(f"gain@{k:.3g}", _gain_policy(env, k)) for k in SWEEP_GAINS]
            + [(f"constant@{w:.3g}rad/s", _constant_policy(env, w)) for w in SWEEP_FREQUENCIES_RAD_S])


def reward_alignment(task: str, episodes: int = 2, seed: int = 0, family: str = "sweep") -> dict[str, Any]:
    """Per split: the family's mean return and score per policy, Spearman(return, score), and the
    reward's regret: the score of the best policy by score less that of the best by return (what
    following the reward to its optimum over the family costs the wearer)."""
    if family not in ALIGNMENT_FAMILIES:
        raise ValueError(f"family must be one of {ALIGNMENT_FAMILIES} (got {family!r})")
    if family == "learned" and task in PAPER_TASKS:
        raise ValueError("the learned family trains on a physics task (the reduced env's learners: reproduce)")
    out: dict[str, Any] = {"task": task, "family": family, "episodes_per_policy": episodes, "seed": seed,
                           "splits": {}}
    policies = None
    for split in ("train", "test"):
        env = make_env(task, split)
        seeds = _seeds(seed, episodes)  # every policy meets the same episodes
        if policies is None or family != "learned":  # the learned policies are trained once
            policies = _alignment_policies(env, family, task, seed)
        rows = []
        for name, policy in policies:
            eps = [_episode(env, policy, s) for s in seeds]
            rows.append({"policy": name, "return": float(np.mean([e["return"] for e in eps])),
                         "score": float(np.mean([e["score"] for e in eps]))})
        env.close()
        ret, score = np.array([r["return"] for r in rows]), np.array([r["score"] for r in rows])
        from scipy import stats

        rho = stats.spearmanr(ret, score).statistic if np.ptp(ret) > 0 and np.ptp(score) > 0 else float("nan")
        best_return, best_score = rows[int(np.argmax(ret))], rows[int(np.argmax(score))]
        rho = None if np.isnan(rho) else float(rho)
        out["splits"][split] = {"spearman": rho, "meets_target": _at_least(rho, ALIGNMENT_SPEARMAN_TARGET),
                                "policies": rows,
                                "best_by_return": best_return["policy"], "best_by_score": best_score["policy"],
                                "score_of_best_by_return": best_return["score"], "best_score": best_score["score"],
                                "regret": best_score["score"] - best_return["score"]}
    return out


#: The fixed rules of :func:`personalization_gap`: gains E_eff = k·E on a log grid, offsets E + c.
GAP_FAMILIES = {"gain": tuple(float(k) for k in np.geomspace(0.1, 30.0, 12)),
                "offset": tuple(float(c) for c in np.linspace(-50.0, 150.0, 11))}


def personalization_gap(task: str, episodes: int = 2, seed: int = 0, family: str = "gain") -> dict[str, Any]:
    """How far the best single fixed rule is from each held-out user's own best rule of the same family.

    Every rule of the family (:data:`GAP_FAMILIES`) meets every held-out user in ``episodes`` test
    episodes (the same seeds for every rule). The population's best rule is the one of the highest
    mean score over the users — chosen on these same episodes, so it is the fixed rule at its best and
    the gap a lower bound — and per user the gap is their own best rule's score less the
    population's rule's score on them."""
    if family not in GAP_FAMILIES:
        raise ValueError(f"family must be one of {sorted(GAP_FAMILIES)} (got {family!r})")
    env = make_env(task, "test")
    spec = env.unwrapped.task_spec
    if spec.users is None:
        env.close()
        raise ValueError(f"task {task!r} has one user: the gap needs held-out users (population, cohort)")
    values = GAP_FAMILIES[family]
    policy = _gain_policy if family == "gain" else _offset_policy
    scores = np.zeros((len(spec.heldout_users), len(values)))
    for u in range(len(spec.heldout_users)):
        seeds = _seeds(seed + 1000 * u, episodes)
        for j, v in enumerate(values):
            act = policy(env, v)
            scores[u, j] = np.mean([_episode(env, act, s, {"user_index": u})["score"] for s in seeds])
    env.close()
    best = int(np.argmax(scores.mean(axis=0)))
    own = scores.argmax(axis=1)
    gaps = scores[np.arange(len(own)), own] - scores[:, best]
    return {"task": task, "family": family, "values": list(values), "episodes_per_user": episodes, "seed": seed,
            "population_best": values[best], "population_best_score": float(scores[:, best].mean()),
            "own_best_score": float(scores.max(axis=1).mean()), "mean_gap": float(gaps.mean()),
            "users": [{"user": u, "strength": spec.heldout_users[u].body.strength, "own_best": values[int(own[u])],
                       "own_best_score": float(scores[u, own[u]]), "population_rule_score": float(scores[u, best]),
                       "gap": float(gaps[u])} for u in range(len(own))]}


def _at_least(value: float | None, target: float) -> bool | None:
    """Whether ``value`` reaches ``target``; None where there is no value (e.g. a user who never relaxes)."""
    return None if value is None else bool(value >= target)


def _median(x: np.ndarray) -> float | None:
    return float(np.median(x)) if len(x) else None


def _rate(x: np.ndarray, threshold: float) -> float | None:
    """The fraction of ``x`` whose magnitude exceeds ``threshold`` (the absolute detector's firing)."""
    return float(np.mean(np.abs(x) > threshold)) if len(x) else None


def _quantile(x: np.ndarray, q: float) -> float | None:
    return float(np.percentile(x, q)) if len(x) else None


def _iqr(x: np.ndarray) -> float | None:
    return float(np.subtract(*np.percentile(x, [75, 25]))) if len(x) else None
