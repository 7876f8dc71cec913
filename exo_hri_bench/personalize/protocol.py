"""The personalization protocol: a new wearer, K trials with them, the gait scored after each.

For each held-out wearer of a task, an algorithm starts (:meth:`Personalizer.start`) from what it
learned on the training wearers or from nothing, then walks K *trials* with that wearer in sequence —
a trial is one test-split episode of them (24–36 s on the ranking tasks), run by
:func:`~exo_hri_bench.control.runner.run_episode` — and after each trial it is told the trial's
*outcome* (:meth:`Personalizer.end_trial`), what a lab could measure: the trial's return under the
task's reward (from E and ω only), the interaction work the exo's estimator saw, Σ|ΔE| (J), and the
trial's length. It acts from what a device sees: the observation and the deployable part of ``info``
(:data:`DEPLOYABLE_INFO`); never the hidden desired gait, the score or the wearer's identity.

Before the first trial and after each one the algorithm's current policy is scored on the same
fresh episodes of that wearer (``score_episodes`` of them, :func:`scoring_seeds`: the same draws for
every algorithm, seed and trial, so a change of score is a change of policy). Between
``begin_trial`` and ``end_trial`` the algorithm acts with what it wants to try and may learn as it
walks; outside a trial ``act`` is the policy it stands by, the one scored, and must not learn.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from exo_hri_bench.control.runner import run_episode

#: The entries of a step's ``info`` a device has (the rest is hidden state, for scoring only).
DEPLOYABLE_INFO = ("time_s", "omega", "rho", "energy", "e_eff", "energy_jump")


@runtime_checkable
class Personalizer(Protocol):
    """A personalization algorithm (third parties: docs/byo-rl.md, loadable as ``module:Class``)."""

    name: str

    def start(self, context: dict[str, Any]) -> None:
        """A new wearer: ``context`` holds ``task``, ``trials`` (K), ``trial_s`` (a trial's longest
        length), ``action_map`` (:class:`~exo_hri_bench.icpg.agent.ActionMap`: action ↔ E_eff),
        ``observation_size`` and ``seed``."""

    def act(self, obs: np.ndarray, info: dict[str, float]) -> np.ndarray:
        """The action for an observation; ``info`` holds only :data:`DEPLOYABLE_INFO`. It may learn
        inside a trial; outside one it is the policy being scored and must not."""

    def begin_trial(self, trial: int) -> None:
        """Trial ``trial`` (0, 1, …) begins: until its end, act with what the algorithm wants to try
        (an optimizer's next candidate); outside trials ``act`` is the policy being scored."""

    def end_trial(self, outcome: dict[str, float]) -> None:
        """A trial ended: ``return``, ``interaction_work_j``, ``duration_s``, ``trial`` (its index)."""

    # Optional: ``observe(obs, reward, info)``, called after each step of a trial with the next
    # observation, the step's reward under the task's deployable reward and the deployable info
    # (a learner's transitions: the action it returned, then this).


def scoring_seeds(user_index: int, n: int) -> list[int]:
    """The seeds of a wearer's scoring episodes: the same for every algorithm, seed and trial, so
    scores compare paired (and best-in-hindsight is found on the very same episodes)."""
    return list(map(int, np.random.SeedSequence([user_index, 2]).generate_state(n)))


def deployable(info: dict) -> dict[str, float]:
    """The part of a step's ``info`` a device has."""
    return {k: info[k] for k in DEPLOYABLE_INFO if k in info}


class _Trial:
    """An observer of a trial: sums |ΔE| of the estimator's energy (the exo's own measurement) and
    hands each step to the algorithm's optional ``observe``."""

    def __init__(self, algorithm) -> None:
        self.work, self._last = 0.0, None
        self._observe = getattr(algorithm, "observe", None)

    def on_reset(self, obs, info) -> None:
        self.work, self._last = 0.0, float(info["energy"])

    def on_step(self, obs, reward, info) -> None:
        e = float(info["energy"])
        self.work += abs(e - self._last)
        self._last = e
        if self._observe is not None:
            self._observe(obs, float(reward), deployable(info))


def run_wearer(algorithm: Personalizer, env, user_index: int, seed: int, trials: int, score_episodes: int,
               context: dict[str, Any] | None = None) -> dict[str, Any]:
    """The protocol for one wearer (``user_index`` of ``env``'s test split) and one seed: the score
    before any trial and after each, the trials' outcomes and the minutes walked before each score."""
    trial_seeds = list(map(int, np.random.SeedSequence([seed, user_index, 1]).generate_state(trials)))
    score_seeds = scoring_seeds(user_index, score_episodes)
    options = {"user_index": user_index}
    policy: Callable = lambda obs, info: algorithm.act(obs, deployable(info))  # noqa: E731

    def score() -> float:
        return float(np.mean([run_episode(env, policy, s, options).info["episode_metrics"]["wearer"]["score"]
                              for s in score_seeds]))

    algorithm.start({"task": env.task_spec.name, "trials": trials, "trial_s": env.task_spec.duration_s,
                     "action_map": env.action_map, "seed": seed,
                     "observation_size": int(env.observation_space.shape[0]), **(context or {})})
    scores, outcomes, minutes = [score()], [], [0.0]
    for k, s in enumerate(trial_seeds):
        trial = _Trial(algorithm)
        algorithm.begin_trial(k)
        result = run_episode(env, policy, s, options, observers=[trial])
        outcome = {"trial": k, "return": result.total_reward, "interaction_work_j": trial.work,
                   "duration_s": float(result.info["time_s"])}
        outcomes.append(outcome)
        algorithm.end_trial(outcome)
        minutes.append(minutes[-1] + outcome["duration_s"] / 60.0)
        scores.append(score())
    return {"user_index": user_index, "seed": seed, "scores": scores, "minutes": minutes, "outcomes": outcomes}
