"""Reinforcement learners as personalization algorithms: they learn from the wearer's trials as they
walk them (stable-baselines3's TD3, SAC and PPO, updated from the protocol's own steps).

* ``td3_scratch`` — the paper's TD3 (its hyperparameters, :class:`baselines.td3.TD3Config`) from
  nothing on the wearer: 64 random steps, then one gradient step per agent step, as the iCPG paper
  trains its agent on one user for 5 episodes.
* ``td3_ft``, ``sac_ft``, ``ppo_ft`` — the leaderboard's learner pretrained on the task's training
  wearers (:data:`PRETRAIN_STEPS`, the board's budget) and fine-tuned on the wearer: the off-policy
  ones one gradient step per agent step from a replay buffer of the wearer's steps alone, PPO one
  update (its epochs over the trial) at each trial's end.

Each acts through the board's residual action around the ACPG (E_eff = E + a · 25 J,
:mod:`baselines.sb3_agents`). Inside a trial they explore (TD3: Gaussian noise σ = 0.1; SAC and PPO:
their stochastic policies) and learn from the step's reward under the task's deployable reward;
outside one they act deterministically, and that policy is scored. Observations are standardized
with the pretrained agent's frozen statistics, or, from scratch, with running statistics of the
wearer's own trials. Every source of randomness is seeded from the protocol's seed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: Steps of pretraining on the training wearers (the leaderboard's default budget, the paper's 5 × 30 s).
PRETRAIN_STEPS = 1500
#: Transitions of the wearer before the first gradient step (the paper's random start steps).
LEARNING_STARTS = 64


class _Statistics:
    """Observation standardization for the replay buffer's samples and the policy (SB3's VecNormalize
    arithmetic): frozen, or updated from the wearer's trial observations."""

    def __init__(self, rms, update: bool) -> None:
        self.rms, self.update = rms, update

    def see(self, obs: np.ndarray) -> None:
        if self.update:
            self.rms.update(np.asarray(obs, np.float64)[None])

    def normalize_obs(self, obs):
        eps, clip = 1e-8, 10.0  # VecNormalize's defaults
        return np.clip((obs - self.rms.mean) / np.sqrt(self.rms.var + eps), -clip, clip).astype(np.float32)

    def normalize_reward(self, reward):
        return reward


class RLPersonalizer:
    """An SB3 learner that fine-tunes (or, with ``pretrained=None`` and TD3, learns from nothing) on
    the wearer's trials. ``pretrained`` is a folder :meth:`baselines.sb3_agents.SB3Agent.save` wrote."""

    def __init__(self, algorithm: str = "td3", pretrained: str | Path | None = None, name: str | None = None) -> None:
        if algorithm not in ("td3", "sac", "ppo"):
            raise ValueError(f"algorithm must be td3, sac or ppo (got {algorithm!r})")
        if pretrained is None and algorithm != "td3":
            raise ValueError("only td3 learns from scratch here (the paper's agent); sac and ppo need pretrained=")
        self.algorithm, self.pretrained = algorithm, None if pretrained is None else Path(pretrained)
        self.name = name or (f"{algorithm}_ft" if pretrained else f"{algorithm}_scratch")
        self._in_trial = False

    # -- the protocol -------------------------------------------------------------------------------
    def start(self, context: dict[str, Any]) -> None:
        import torch
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        from baselines.registry import agent_class
        from baselines.td3 import TD3Config

        torch.set_num_threads(1)
        self._noise = TD3Config().action_noise_sigma
        seed = int(context["seed"])
        self._map, self._rng = context["action_map"], np.random.default_rng([seed, 5])
        if self.pretrained is not None:
            agent = agent_class(self.algorithm).load(self.pretrained)
            if agent._obs_rms is None or agent.residual_j is None:
                raise ValueError(f"{self.pretrained}: a pretrained agent with a residual action and observation "
                                 "statistics is needed")
            self._model, self._scale = agent._model, agent.residual_j
            self._stats = _Statistics(agent._obs_rms, update=False)
        else:
            from baselines.sb3_agents import RESIDUAL_J

            n = int(context["observation_size"])
            self._model, self._scale = _scratch_td3(n, seed), RESIDUAL_J
            self._stats = _Statistics(RunningMeanStd(shape=(n,)), update=True)
        self._model.set_random_seed(seed)
        self._model.set_logger(Logger(folder=None, output_formats=[]))
        self._model._vec_normalize_env = self._stats  # the replay buffer standardizes its samples with it
        self._steps, self._last = 0, None
        self._ppo: list = []

    def begin_trial(self, trial: int) -> None:
        self._in_trial, self._last, self._ppo = True, None, []

    def act(self, obs, info) -> np.ndarray:
        from baselines.sb3_agents import residual_to_env

        raw = np.asarray(obs, np.float32)
        if self._in_trial:
            self._stats.see(raw)
            kept, a = self._explore(raw)
            self._last = (raw, kept)
        else:
            a, _ = self._model.predict(self._stats.normalize_obs(raw), deterministic=True)
        return residual_to_env(self._map, self._scale, float(raw[0]), a)

    def observe(self, obs, reward: float, info) -> None:
        """One trial step's outcome: the next observation and the task's reward (learning happens here)."""
        if self._last is None:
            return
        raw, a = self._last
        nxt = np.asarray(obs, np.float32)
        self._steps += 1
        if self.algorithm == "ppo":
            self._ppo.append((raw, a, float(reward), nxt))
            return
        buf = self._model.replay_buffer
        buf.add(raw[None], nxt[None], np.asarray(a, np.float32).reshape(1, -1), np.array([reward], np.float32),
                np.array([False]), [{}])
        if buf.size() >= LEARNING_STARTS:
            self._model.train(gradient_steps=1, batch_size=self._model.batch_size)

    def end_trial(self, outcome: dict[str, float]) -> None:
        self._in_trial = False
        if self.algorithm == "ppo" and len(self._ppo) > 1:
            self._ppo_update()

    # -- acting and learning ------------------------------------------------------------------------
    def _explore(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the action the learner keeps for its update, the action walked) for a trial step."""
        if self.algorithm == "td3":
            if self.pretrained is None and self._steps < LEARNING_STARTS:
                a = self._rng.uniform(-1.0, 1.0, size=1).astype(np.float32)
            else:
                a, _ = self._model.predict(self._stats.normalize_obs(raw), deterministic=True)
                a = np.clip(a + self._rng.normal(0.0, self._noise, size=a.shape), -1.0, 1.0).astype(np.float32)
            return a, a
        if self.algorithm == "sac":
            a, _ = self._model.predict(self._stats.normalize_obs(raw), deterministic=False)
            return a, a
        import torch

        with torch.no_grad():  # PPO samples its Gaussian; the update needs the unclipped sample
            action, _, _ = self._model.policy(torch.as_tensor(self._stats.normalize_obs(raw))[None])
        a = action.numpy().reshape(-1).astype(np.float32)
        return a, np.clip(a, -1.0, 1.0)

    def _ppo_update(self) -> None:
        """One PPO update (its epochs and minibatches) over the trial's steps, the last bootstrapped
        (a trial ends by its time limit, not by a terminal state)."""
        import torch
        from stable_baselines3.common.buffers import RolloutBuffer

        m = self._model
        buf = RolloutBuffer(len(self._ppo), m.observation_space, m.action_space, device="cpu", gamma=m.gamma,
                            gae_lambda=m.gae_lambda, n_envs=1)
        norm = self._stats.normalize_obs
        with torch.no_grad():
            for i, (raw, a, r, _) in enumerate(self._ppo):
                obs_t = torch.as_tensor(norm(raw))[None]
                act_t = torch.as_tensor(np.asarray(a, np.float32).reshape(1, -1))
                value, log_prob, _ = m.policy.evaluate_actions(obs_t, act_t)
                buf.add(norm(raw)[None], np.asarray(a, np.float32).reshape(1, -1), np.array([r], np.float32),
                        np.array([i == 0], np.float32), value, log_prob)
            last = m.policy.predict_values(torch.as_tensor(norm(self._ppo[-1][3]))[None])
        buf.compute_returns_and_advantage(last_values=last, dones=np.array([False]))
        m.rollout_buffer = buf
        m.train()
        self._ppo = []


def _scratch_td3(n: int, seed: int):
    """A fresh TD3 with the paper's hyperparameters (its exploration is :data:`TD3_NOISE`, added when
    acting), its spaces the residual action's and an ``n``-number observation's; its output layer at
    zero, so it starts at the ACPG like the board's learners."""
    import gymnasium as gym
    import stable_baselines3

    from baselines.sb3_agents import _zero_output_layer
    from baselines.td3 import TD3Config

    c = TD3Config()

    class _Spaces(gym.Env):  # spaces only: the protocol steps the wearer, not SB3
        observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    model = stable_baselines3.TD3("MlpPolicy", _Spaces(), seed=seed, verbose=0, device="cpu",
                                  learning_rate=c.learning_rate, learning_starts=c.learning_starts,
                                  batch_size=c.batch_size, gamma=c.gamma, tau=c.tau, policy_delay=c.policy_delay,
                                  target_policy_noise=c.target_policy_noise,
                                  policy_kwargs={"net_arch": list(c.net_arch)})
    _zero_output_layer(model)
    return model


def pretrain(algorithm: str, task: str, seed: int, folder: str | Path, steps: int = PRETRAIN_STEPS) -> str:
    """Train the leaderboard's ``algorithm`` on ``task``'s training wearers (``steps`` env steps,
    ``seed``) and save it in ``folder``; returns the folder."""
    from baselines.registry import make_agent
    from exo_hri_bench.envs.indego import IndegoEnv

    agent = make_agent(algorithm)
    agent.train(lambda: IndegoEnv(task, split="train"), steps, seed)
    agent.save(folder)
    return str(folder)
