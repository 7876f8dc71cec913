"""Agents by name. ``make_agent("td3")``; an unknown name lists the valid ones. A researcher's own
agent can be named ``package.module:Class`` without registering it."""

from __future__ import annotations

import importlib
import re
from typing import Any

from baselines.base import AGENT_METHODS

#: name -> "module:Class"
AGENTS: dict[str, str] = {
    "acpg": "baselines.acpg:ACPGAgent",
    "fixed_gain": "baselines.fixed_gain:FixedGainAgent",
    "fixed_gain_score": "baselines.fixed_gain:ScoreTunedFixedGainAgent",
    "constant": "baselines.constant:ConstantAgent",
    "open_loop": "baselines.open_loop:OpenLoopAgent",
    "offset": "baselines.offset:OffsetAgent",
    "affine": "baselines.affine:AffineAgent",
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
#: The gaming probes, every one tuned by the score on the training split (random aside): policies
#: that adapt nothing to the wearer. A ranked row means something only above all of them (the board
#: marks each row that is not, intervals apart over training seeds).
PROBES = ("open_loop", "affine", "offset", "constant", "fixed_gain_score", "random")


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def agent_class(name: str):
    """The class of registered agent ``name``, or of ``package.module:Class``: a class with the
    agent protocol's methods (train, act, save, load), checked before anything is made of it — a
    function (``os:system``) or a class that is no agent (``json:JSONDecoder``) is refused by name."""
    if not isinstance(name, str):
        raise ValueError(f"an agent is named by a string (got {type(name).__name__})")
    target = AGENTS.get(name, name if ":" in name else None)
    if target is None:
        raise ValueError(f"unknown agent {name!r}; valid: {sorted(AGENTS)} (or 'module:Class')")
    module, sep, cls = target.partition(":")
    if not (all(_IDENTIFIER.fullmatch(p) for p in module.split(".")) and _IDENTIFIER.fullmatch(cls)):
        raise ValueError(f"agent {name!r}: expected 'package.module:Class' (dotted names, one colon)")
    try:
        obj = getattr(importlib.import_module(module), cls)
    except Exception as exc:  # noqa: BLE001  (ImportError, AttributeError, or the module's own failure)
        raise ValueError(f"agent {name!r}: cannot import {target} ({type(exc).__name__}: {exc})") from None
    if not isinstance(obj, type):
        raise ValueError(f"agent {name!r}: {target} is a {type(obj).__name__}, not a class")
    missing = [m for m in AGENT_METHODS if not callable(getattr(obj, m, None))]
    if missing:
        raise ValueError(f"agent {name!r}: {target} is not an agent (it lacks {', '.join(missing)}; "
                         "see baselines/base.py's Agent protocol)")
    return obj


def make_agent(name: str, **config: Any):
    """A fresh agent of registered name ``name`` (or ``module:Class``)."""
    return agent_class(name)(**config)
