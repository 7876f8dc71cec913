"""Personalization algorithms over one small parametrisation of E_eff, and the references they are
measured against.

Every algorithm here acts by an affine rule of the wearer's energy, E_eff = g·E + c, with θ = (log₂ g,
c / 100 J) in the box [−3, 3] × [−1, 1] (g from 1/8 to 8, c from −100 to 100 J); θ = (0, 0) is the
ACPG. Between trials the human-in-the-loop optimizers propose the next θ from the trials' outcomes
(one trial per evaluation, as the HILO studies evaluate one controller setting per bout of walking),
and the policy scored after a trial is the best θ the outcomes have shown so far (the incumbent).
They start from the population policy when the protocol's context gives one (``population_theta``:
what was learned on the training wearers), else from the ACPG.

* :class:`ACPGPersonalizer` — no adaptation (E_eff = E).
* :class:`FixedPersonalizer` — one θ for every wearer, chosen before any wearer is met: the
  population policy of this parametrisation.
* :class:`CMAESPersonalizer` — CMA-ES (``cma``, Hansen's pycma), as in Zhang et al. 2017 (Science),
  whose generations of 8 ankle-exoskeleton settings were each walked and scored by metabolic cost;
  here a generation is as small as CMA-ES allows in two dimensions so that K = 4 trials finish one.
* :class:`BOPersonalizer` — Bayesian optimization with a Gaussian process (Optuna's ``GPSampler``),
  as in Kim et al. 2017 (PLoS ONE) and Ding et al. 2018 (Science Robotics). Optuna rather than
  BoTorch: its ask/tell loop is a few lines, its GP sampler is built on torch (already a dependency)
  and it is seeded for reproducibility; BoTorch would add its own dependency tree for the same GP-EI.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: The box of θ = (log₂ g, c / 100 J).
LOW, HIGH = np.array([-3.0, -1.0]), np.array([3.0, 1.0])
OFFSET_SCALE_J = 100.0
#: What the optimizers maximize by default: the trial's return under the task's reward.
OUTCOMES = ("return", "neg_interaction_work")


def affine(theta) -> tuple[float, float]:
    """(g, c in J) of θ, θ clipped to the box."""
    x = np.clip(np.asarray(theta, float), LOW, HIGH)
    return float(2.0 ** x[0]), float(OFFSET_SCALE_J * x[1])


def objective(outcome: dict[str, float], kind: str) -> float:
    """The number an optimizer maximizes, from a trial's deployable outcome."""
    if kind == "return":
        return float(outcome["return"])
    if kind == "neg_interaction_work":
        return -float(outcome["interaction_work_j"]) / max(float(outcome["duration_s"]), 1e-9)
    raise ValueError(f"outcome must be one of {OUTCOMES} (got {kind!r})")


class _Affine:
    """Acts by θ's rule; ``start`` binds the wearer's action map."""

    name = "affine"

    def __init__(self, outcome: str = "return") -> None:
        if outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES} (got {outcome!r})")
        self.outcome = outcome
        self.theta = np.zeros(2)
        self._map = None

    def start(self, context: dict[str, Any]) -> None:
        self._map = context["action_map"]
        self._rule = affine(self.theta)

    def act(self, obs, info) -> np.ndarray:
        g, c = self._active
        return self._map.for_effective_energy(g * float(obs[0]) + c, float(obs[0]))

    @property
    def _active(self) -> tuple[float, float]:
        """The rule acted by now: the standing one (an optimizer's trials walk their proposal)."""
        return self._rule

    def begin_trial(self, trial: int) -> None:
        pass

    def end_trial(self, outcome: dict[str, float]) -> None:
        pass

    def _set(self, theta) -> None:
        self.theta = np.clip(np.asarray(theta, float), LOW, HIGH)
        self._rule = affine(self.theta)


class ACPGPersonalizer(_Affine):
    """No adaptation: E_eff = E for every wearer and trial."""

    name = "acpg"


class FixedPersonalizer(_Affine):
    """One θ for every wearer (the population policy of this parametrisation), chosen beforehand."""

    name = "fixed"

    def __init__(self, theta=(0.0, 0.0), **kw) -> None:
        super().__init__(**kw)
        self._set(theta)


class _Optimizer(_Affine):
    """Proposes a θ per trial; the incumbent (best outcome so far) is the policy between trials."""

    def start(self, context: dict[str, Any]) -> None:
        self._seed = int(context["seed"])
        # where the search starts, and the policy until a trial says better: the population policy
        # when the protocol gives one (what was learned on the training wearers), else the ACPG
        self._x0 = np.clip(np.asarray(context.get("population_theta", (0.0, 0.0)), float), LOW, HIGH)
        self._best = (-math.inf, self._x0.copy())
        self._begin()
        self._set(self._best[1])
        self._map = context["action_map"]
        self._proposal = self._propose()

    @property
    def _active(self) -> tuple[float, float]:
        return affine(self._proposal) if self._in_trial else self._rule

    _in_trial = False

    def begin_trial(self, trial: int) -> None:
        self._in_trial = True  # the trial walks the proposal

    def end_trial(self, outcome: dict[str, float]) -> None:
        self._in_trial = False
        value = objective(outcome, self.outcome)
        self._tell(self._proposal, value)
        if value > self._best[0]:
            self._best = (value, np.array(self._proposal, float))
            self._set(self._best[1])
        self._proposal = self._propose()


class CMAESPersonalizer(_Optimizer):
    """CMA-ES over θ from the start point (x0; σ0 = 1 in θ's units), population 4, bounded to the box."""

    name = "cmaes"

    def __init__(self, sigma0: float = 1.0, popsize: int = 4, **kw) -> None:
        super().__init__(**kw)
        self.sigma0, self.popsize = float(sigma0), int(popsize)

    def _begin(self) -> None:
        import cma

        self._es = cma.CMAEvolutionStrategy(self._x0.tolist(), self.sigma0, {
            "bounds": [LOW.tolist(), HIGH.tolist()], "popsize": self.popsize, "seed": self._seed + 1,
            "verbose": -9, "verb_log": 0, "verb_disp": 0})
        self._pending: list[np.ndarray] = []
        self._told: list[tuple[np.ndarray, float]] = []

    def _propose(self) -> np.ndarray:
        if not self._pending:
            self._pending = [np.asarray(x, float) for x in self._es.ask()]
        return self._pending[0]

    def _tell(self, theta, value: float) -> None:
        self._pending.pop(0)
        self._told.append((np.asarray(theta, float), value))
        if len(self._told) == self.popsize:  # a generation walked: CMA-ES minimizes, so the negative
            xs, vs = zip(*self._told, strict=True)
            self._es.tell(list(xs), [-v for v in vs])
            self._told = []


class BOPersonalizer(_Optimizer):
    """GP Bayesian optimization over θ (Optuna's GPSampler, expected improvement), its first
    evaluation the start point, seeded."""

    name = "bo"

    def _begin(self) -> None:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.ERROR)  # (its notice that greenlet would parallelize)
        self._study = optuna.create_study(direction="maximize",
                                          sampler=optuna.samplers.GPSampler(seed=self._seed, n_startup_trials=2))
        self._study.enqueue_trial({"log2_gain": float(self._x0[0]), "offset": float(self._x0[1])})
        self._trial = None

    def _propose(self) -> np.ndarray:
        import optuna

        self._trial = self._study.ask({"log2_gain": optuna.distributions.FloatDistribution(LOW[0], HIGH[0]),
                                       "offset": optuna.distributions.FloatDistribution(LOW[1], HIGH[1])})
        return np.array([self._trial.params["log2_gain"], self._trial.params["offset"]])

    def _tell(self, theta, value: float) -> None:
        self._study.tell(self._trial, value)


ALGORITHMS = {"acpg": ACPGPersonalizer, "fixed": FixedPersonalizer, "cmaes": CMAESPersonalizer,
              "bo": BOPersonalizer}
#: The reinforcement learners (:mod:`exo_hri_bench.personalize.learners`): name -> (algorithm, pretrained).
LEARNERS = {"td3_scratch": ("td3", False), "td3_ft": ("td3", True), "sac_ft": ("sac", True), "ppo_ft": ("ppo", True)}
