"""Privileged diagnostic learners: the benchmark's PPO with hidden information added, rung by rung.

``ppo_tracking`` trains on the privileged tracking reward −K_track (ω − ω_d)² and acts on the task's
deployable observation; ``ppo_sees_desired`` also sees ω_d − ω, in training and when it acts. Both
are the registered ``ppo`` (same residual around the ACPG, same hyperparameters) with
:class:`~baselines.sb3_agents.SB3Agent`'s ``training_reward`` and ``observe_desired`` set, so beside
``ppo`` and the oracle they tell how much of a learner's gap to the ACPG the deployable reward, the
observation or the learner and its budget account for (docs/leaderboard.md). A leaderboard shows
them as bounds (†), not ranked; ``validate`` refuses them.
"""

from __future__ import annotations

from baselines.sb3_agents import PPOAgent


class PPOTrackingAgent(PPOAgent):
    """PPO trained on the privileged tracking reward; acts on the deployable observation."""

    name = "ppo_tracking"

    def __init__(self, **config) -> None:
        super().__init__(**{"training_reward": "tracking", **config})


class PPOSeesDesiredAgent(PPOAgent):
    """PPO trained on the tracking reward that also sees ω_d − ω: the whole hidden state a policy needs."""

    name = "ppo_sees_desired"

    def __init__(self, **config) -> None:
        super().__init__(**{"training_reward": "tracking", "observe_desired": True, **config})
