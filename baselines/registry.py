"""Agents by name. ``make_agent("td3")``; an unknown name lists the valid ones. A researcher's own
agent can be named ``package.module:Class`` without registering it."""

from __future__ import annotations

import importlib
from typing import Any

#: name -> "module:Class"
AGENTS: dict[str, str] = {
    "acpg": "baselines.acpg:ACPGAgent",
    "fixed_gain": "baselines.fixed_gain:FixedGainAgent",
    "fixed_gain_score": "baselines.fixed_gain:ScoreTunedFixedGainAgent",
    "constant": "baselines.constant:ConstantAgent",
    "oracle": "baselines.oracle:OracleAgent",
    "random": "baselines.random_agent:RandomAgent",
    "td3": "baselines.td3:TD3Agent",
    "sac": "baselines.sb3_agents:SACAgent",
    "ppo": "baselines.sb3_agents:PPOAgent",
    "ddpg": "baselines.sb3_agents:DDPGAgent",
    "template": "baselines.template_agent:TemplateAgent",
    "ppo_tracking": "baselines.privileged_learners:PPOTrackingAgent",
    "ppo_sees_desired": "baselines.privileged_learners:PPOSeesDesiredAgent",
}
#: Agents that learn (they get the training budget); the others only calibrate or bind.
LEARNERS = ("td3", "sac", "ppo", "ddpg")
#: Learners given hidden information (:mod:`baselines.privileged_learners`): bounds, never ranked.
PRIVILEGED_LEARNERS = ("ppo_tracking", "ppo_sees_desired")
#: The non-adaptive yardsticks, tuned by the score on the training users: an agent that does not beat
#: both has not shown personalization (the leaderboard says which do).
YARDSTICKS = ("constant", "fixed_gain_score")


def agent_class(name: str):
    target = AGENTS.get(name, name if ":" in name else None)
    if target is None:
        raise ValueError(f"unknown agent {name!r}; valid: {sorted(AGENTS)} (or 'module:Class')")
    module, cls = target.split(":")
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"agent {name!r}: cannot import {target} ({exc})") from exc


def make_agent(name: str, **config: Any):
    """A fresh agent of registered name ``name`` (or ``module:Class``)."""
    return agent_class(name)(**config)
