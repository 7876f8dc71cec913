"""The Agent protocol every leaderboard entry follows, and a small base class for it.

An agent is trained on an *env factory* (each call gives a fresh Gymnasium env of the task's
training split) within a budget of environment steps and a seed, then acts on observations. It may
be saved and loaded. ``act`` also receives the step's ``info``; only agents marked ``privileged``
(the oracle) may read hidden state from it — the leaderboard marks their rows as upper bounds.

To submit an algorithm: copy ``baselines/template_agent.py``, keep the four methods, register the
class in ``baselines/registry.py`` (or pass ``module:Class`` to ``--agents``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from exo_hri_bench.control.runner import run_episode
from exo_hri_bench.icpg.agent import ActionMap

EnvFactory = Callable[[], Any]


@runtime_checkable
class Agent(Protocol):
    name: str
    #: True when ``act`` reads hidden state (ω_d) from ``info``: an upper bound, not a method.
    privileged: bool

    def train(self, env_factory: EnvFactory, budget_steps: int, seed: int) -> None:
        """Learn on envs from ``env_factory`` using at most ``budget_steps`` env steps."""

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action (float32, shape (1,), in [-1, 1]) for observation ``obs``."""

    def save(self, path: str | Path) -> None:
        """Write everything :meth:`load` needs into folder ``path``."""

    @classmethod
    def load(cls, path: str | Path) -> Agent:
        """The agent saved in ``path``."""


#: The methods an agent class must have (the :class:`Agent` protocol), checked before it is made.
AGENT_METHODS = ("train", "act", "save", "load")


class AgentError(ValueError):
    """An agent broke its contract: one of its methods raised, or it took too long to decide. The
    message names the agent, the method and what went wrong."""


def guarded(agent, method: str, *args):
    """``agent.<method>(*args)``; whatever it raises becomes an :class:`AgentError` naming it."""
    try:
        return getattr(agent, method)(*args)
    except AgentError:
        raise
    except Exception as exc:  # noqa: BLE001  (third-party code: any exception is the agent's)
        who = agent.__name__ if isinstance(agent, type) else type(agent).__name__
        raise AgentError(f"agent {who}: {method}() raised {type(exc).__name__}: {exc}") from exc


def act(agent, obs, info):
    """The agent's action for ``obs`` (:func:`guarded`)."""
    return guarded(agent, "act", obs, info)


class BaseAgent:
    """Helpers for simple agents: binds the action map at training time, saves ``state`` as JSON."""

    name = "base"
    privileged = False

    def __init__(self, **config: Any) -> None:
        self.config = dict(config)
        self.actions: ActionMap | None = None
        self.state: dict[str, Any] = {}

    def bind(self, env_factory: EnvFactory) -> None:
        """Read the action semantics from a fresh env of the factory."""
        env = env_factory()
        self.actions = ActionMap.of(env)
        env.close()

    def train(self, env_factory: EnvFactory, budget_steps: int, seed: int) -> None:
        self.bind(env_factory)

    def _require_bound(self) -> ActionMap:
        if self.actions is None:
            raise RuntimeError(f"{type(self).__name__}.act called before train() or load()")
        return self.actions

    def save(self, path: str | Path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        doc = {"name": self.name, "config": self.config, "state": self.state,
               "actions": self.actions.to_dict() if self.actions else None}
        (path / "agent.json").write_text(json.dumps(doc, indent=2))

    @classmethod
    def load(cls, path: str | Path) -> BaseAgent:
        doc = json.loads((Path(path) / "agent.json").read_text())
        agent = cls(**doc["config"])
        agent.state = doc["state"]
        if doc["actions"] is not None:
            agent.actions = ActionMap(**doc["actions"])
        return agent


#: What a tuned baseline maximizes on the training split: the env's reward (what learners optimize),
#: or the leaderboard's score (:func:`exo_hri_bench.icpg.metrics.score_of`, from the episode's metrics).
OBJECTIVES = ("return", "score")


def episode_value(total_reward: float, info: dict, objective: str) -> float:
    """An episode's value under ``objective`` (its last step's ``info`` carries the episode metrics)."""
    if objective == "return":
        return float(total_reward)
    if objective == "score":
        from exo_hri_bench.icpg.metrics import score_of

        return score_of(info["episode_metrics"])
    raise ValueError(f"objective must be one of {OBJECTIVES} (got {objective!r})")


def grid_search(env, candidates, policy_for, seeds, objective: str) -> tuple[float, dict[str, float]]:
    """The candidate whose policy has the best mean ``objective`` over episodes of ``seeds`` (the
    larger candidate on ties), and every candidate's mean. ``policy_for(c)`` is an ``act(obs, info)``."""
    best, table = (-np.inf, candidates[0]), {}
    for c in candidates:
        act = policy_for(c)
        runs = [run_episode(env, act, s) for s in seeds]
        value = float(np.mean([episode_value(r.total_reward, r.info, objective) for r in runs]))
        table[f"{c:.6g}"] = value
        best = max(best, (value, c))
    return float(best[1]), table


def budgeted_grid(candidates: tuple[float, ...], per_candidate: int, budget_steps: int | None, horizon: int,
                  spacing: str = "log") -> tuple[tuple[float, ...], int]:
    """The grid and episodes per candidate a step budget affords: at least 3 candidates of one episode,
    the grid thinned evenly (in log or linear spacing) over the same range."""
    if budget_steps is None:
        return candidates, per_candidate
    affordable = max(1, budget_steps // horizon)
    per = max(1, min(per_candidate, affordable // 3))
    n = max(3, min(len(candidates), affordable // per))
    space = np.geomspace if spacing == "log" else np.linspace
    return tuple(float(c) for c in space(min(candidates), max(candidates), n)), per
