"""stable-baselines3 agents behind the Agent protocol: one wrapper, one small class per algorithm.

Observations are standardized with SB3's ``VecNormalize`` running statistics, frozen after training
(E spans 1–100 J across users while ω spans ~1 rad/s). torch is imported only when an agent trains
or loads, on one thread by default: on this 2-core class of machine a small MLP trains fastest
single-threaded. Hyperparameters are SB3's defaults unless a subclass says otherwise (TD3: the
paper's, ``baselines/td3.py``).

**A residual around the ACPG** (``residual_j``, the registered learners' default): the policy's
action a ∈ [−1, 1] is a correction to the ACPG, E_eff = E + a · ``residual_j`` (J), with E the
energy the agent observes (``obs[0]``), mapped to whatever action mode the env has; the policy's
output layer starts at zero, so the untrained policy *is* the ACPG, and learning moves it only as
far as the correction's scale. This is residual policy learning (Silver et al. 2018, arXiv
1812.06298; Johannink et al. 2019, ICRA) applied to the paper's own controller: the paper's agent
learns E_eff whole (``residual_j=None``), and at this benchmark's budgets that policy starts far
from any good one and rarely reaches one (docs/leaderboard.md, "Learners").

**Privileged diagnostics** (never the benchmark's learners): ``training_reward="tracking"`` trains
on the privileged tracking reward −K_track (ω − ω_d)² instead of the task's deployable one, and
``observe_desired=True`` adds the hidden ω_d − ω to what the policy sees (in training and when it
acts). Either reads hidden state, so the agent is ``privileged`` and a leaderboard shows it as a
bound, not ranked. Beside the deployable learner and the oracle they split a learner's gap to the
ACPG into what the reward, the observation and the learner itself account for
(docs/leaderboard.md, "How much of the gap is the reward").
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from exo_hri_bench.icpg.agent import ActionMap
from exo_hri_bench.validation import ConfigError

#: Default scale of the residual correction (J): ±25 J moves the iCPG's steady cadence by ±0.18 rad/s
#: (ψ_ω = 0.0072 rad/s per J), a few of the users' bands (±0.05 rad/s), not the whole safe range.
RESIDUAL_J = 25.0
#: What a learner trains on (``training_reward``): the task's own deployable reward, or the
#: privileged tracking reward (:mod:`exo_hri_bench.icpg.rewards`).
TRAINING_REWARDS = ("task", "tracking")
#: K_track of the tracking reward a diagnostic learner trains on ((s/rad)²): a 0.3 rad/s miss costs
#: 0.9 per agent step, the size of the task rewards' larger per-step terms. Chosen once, not tuned.
TRACKING_K = 10.0


class ResidualAction(gym.ActionWrapper):
    """The env seen through the residual action: a ∈ [−1, 1] ↦ E_eff = E + a · ``scale_j``, E being
    the observed energy (``obs[0]``), in the env's own action mode."""

    def __init__(self, env, scale_j: float) -> None:
        super().__init__(env)
        self.scale_j, self.actions, self._energy = float(scale_j), ActionMap.of(env), 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._energy = float(obs[0])
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        self._energy = float(obs[0])
        return obs, reward, terminated, truncated, info

    def action(self, action):
        return residual_to_env(self.actions, self.scale_j, self._energy, action)


def residual_to_env(actions: ActionMap, scale_j: float, energy: float, action) -> np.ndarray:
    """The env action for residual action ``action`` when the observed energy is ``energy`` (J)."""
    a = float(np.asarray(action, float).reshape(-1)[0])
    if not math.isfinite(a):
        raise FloatingPointError(f"residual action is not finite ({action!r})")
    e_eff = ActionMap("residual", scale_j).effective_energy(min(max(a, -1.0), 1.0), energy)
    return actions.for_effective_energy(e_eff, energy)


def desired_gap(info: dict | None) -> float:
    """ω_d − ω (rad/s) from a step's ``info``: hidden state, which only a privileged agent reads."""
    try:
        return float(info["omega_desired"]) - float(info["omega"])
    except (TypeError, KeyError) as exc:
        raise ValueError("an agent that observes the desired frequency needs the step's info with 'omega_desired' "
                         f"and 'omega' (got {type(info).__name__}: {exc})") from None


def with_desired_gap(obs, gap: float) -> np.ndarray:
    """The observation a policy that sees the desired frequency gets: ``obs`` and ω_d − ω, float32."""
    return np.append(obs, gap).astype(np.float32)


class DesiredGapObservation(gym.ObservationWrapper):
    """The env's observation with the hidden ω_d − ω appended (privileged; :func:`desired_gap`)."""

    def __init__(self, env) -> None:
        super().__init__(env)
        low, high = env.observation_space.low, env.observation_space.high
        self.observation_space = gym.spaces.Box(np.append(low, -10.0).astype(np.float32),
                                                np.append(high, 10.0).astype(np.float32), dtype=np.float32)
        self._gap = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._gap = desired_gap(info)
        return self.observation(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._gap = desired_gap(info)
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, obs):
        return with_desired_gap(obs, self._gap)


def tracking_env(env_factory):
    """A fresh env from ``env_factory`` whose reward is the privileged tracking reward (K_track =
    :data:`TRACKING_K`), everything else the factory's (its reward's safety ranges included)."""
    env = env_factory()
    base = env.unwrapped
    if not callable(getattr(base, "with_reward", None)):
        env.close()
        raise ConfigError(f"training_reward='tracking' needs an env with with_reward(); {type(base).__name__} has none")
    tracked = base.with_reward(replace(base.reward_config, kind="tracking", k_tracking=TRACKING_K))
    env.close()
    return tracked


def _zero_output_layer(model) -> None:
    """Make the policy's action (mean) layer output 0 everywhere: the untrained policy is the ACPG."""
    import torch

    policy = model.policy
    layers = [getattr(policy, "action_net", None)]  # PPO
    for actor in (getattr(policy, "actor", None), getattr(policy, "actor_target", None)):
        if actor is not None:  # TD3 / DDPG: a Sequential ending in Linear, Tanh; SAC: a ``mu`` Linear
            layers.append(actor.mu if isinstance(actor.mu, torch.nn.Linear)
                          else [m for m in actor.mu if isinstance(m, torch.nn.Linear)][-1])
    with torch.no_grad():
        for layer in layers:
            if layer is not None:
                layer.weight.zero_()
                layer.bias.zero_()


class SB3Agent:
    """Train an SB3 algorithm on an env factory within a step budget; act deterministically after."""

    name = "sb3"
    algorithm = ""  # attribute of stable_baselines3

    def __init__(self, normalize_observations: bool = True, torch_threads: int = 1,
                 residual_j: float | None = RESIDUAL_J, training_reward: str = "task", observe_desired: bool = False,
                 **hyperparameters: Any) -> None:
        self.normalize_observations = bool(normalize_observations)
        self.torch_threads = int(torch_threads)
        name = type(self).__name__
        if residual_j is not None and (isinstance(residual_j, bool) or not (isinstance(residual_j, int | float)
                                                                        and 0 < residual_j <= 1000)):
            raise ConfigError(f"{name}.residual_j must be None or in (0, 1000] J (got {residual_j!r})")
        if training_reward not in TRAINING_REWARDS:
            raise ConfigError(f"{name}.training_reward must be one of {TRAINING_REWARDS} (got {training_reward!r})")
        if not isinstance(observe_desired, bool):
            raise ConfigError(f"{name}.observe_desired must be True or False (got {observe_desired!r})")
        self.residual_j = None if residual_j is None else float(residual_j)
        self.training_reward, self.observe_desired = training_reward, observe_desired
        self.hyperparameters = dict(hyperparameters)
        self._model = None
        self._obs_rms = None
        self.actions: ActionMap | None = None

    @property
    def privileged(self) -> bool:
        """Reads hidden state in training or acting: a leaderboard bound, not a ranked method."""
        return self.training_reward != "task" or self.observe_desired

    def _algorithm_kwargs(self, venv, seed: int) -> dict[str, Any]:
        return dict(self.hyperparameters)

    def train(self, env_factory, budget_steps: int, seed: int = 0, progress: bool = False,
              checkpoints: tuple[int, ...] = (), on_checkpoint=None):
        """Learn for ``budget_steps`` env steps. With ``checkpoints`` (steps within the budget) and
        ``on_checkpoint(steps, agent)``, learning pauses at each and the callback gets a frozen copy
        of the agent as it is then (``bench alignment``'s learned family)."""
        import stable_baselines3
        import torch
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        torch.set_num_threads(self.torch_threads)
        tracking, desired, scale = self.training_reward == "tracking", self.observe_desired, self.residual_j
        if scale is not None:
            probe = env_factory()
            self.actions = ActionMap.of(probe)
            probe.close()

        def make():  # the task's env; its reward swapped, ω_d − ω appended, the action a residual, if asked
            env = tracking_env(env_factory) if tracking else env_factory()
            env = DesiredGapObservation(env) if desired else env
            return ResidualAction(env, scale) if scale is not None else env

        venv = DummyVecEnv([make])
        if self.normalize_observations:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        venv.seed(seed)
        algo = getattr(stable_baselines3, self.algorithm)
        self._model = algo("MlpPolicy", venv, seed=seed, verbose=0, device="cpu",
                           **self._algorithm_kwargs(venv, seed))
        if self.residual_j is not None:
            _zero_output_layer(self._model)
        # SB3's default logger at verbose=0 still creates an empty tempdir/SB3-<time> folder per
        # learn(): a leaderboard left thousands of them. A logger with no outputs writes nothing.
        self._model.set_logger(Logger(folder=None, output_formats=[]))
        done = 0
        for stop in sorted({int(c) for c in checkpoints if 0 <= c <= budget_steps} | {int(budget_steps)}):
            if stop > done:
                self._model.learn(total_timesteps=stop - done, progress_bar=progress, reset_num_timesteps=done == 0)
                done = stop
            if self.normalize_observations:
                self._obs_rms = venv.obs_rms
            if on_checkpoint is not None and stop in checkpoints:
                on_checkpoint(stop, self._frozen())
        return self

    def _frozen(self):
        """A copy of this agent as it is now, through save and load (the env stays behind)."""
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            self.save(tmp)
            return type(self).load(tmp)

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        if self._obs_rms is None:
            return obs
        eps, clip = 1e-8, 10.0  # VecNormalize's defaults
        return np.clip((obs - self._obs_rms.mean) / np.sqrt(self._obs_rms.var + eps), -clip, clip)

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        if self._model is None:
            raise RuntimeError(f"{type(self).__name__}.act called before train() or load()")
        obs = np.asarray(obs, np.float32)
        seen = with_desired_gap(obs, desired_gap(info)) if self.observe_desired else obs
        action, _ = self._model.predict(self._normalize(seen), deterministic=True)
        if not np.all(np.isfinite(action)):
            raise FloatingPointError(f"{self.name} policy returned a non-finite action {action!r}")
        if self.residual_j is not None:
            return residual_to_env(self.actions, self.residual_j, float(obs[0]), action)
        return np.asarray(action, np.float32).reshape(-1)

    def _config(self) -> dict[str, Any]:
        return {"normalize_observations": self.normalize_observations, "torch_threads": self.torch_threads,
                "residual_j": self.residual_j, "training_reward": self.training_reward,
                "observe_desired": self.observe_desired, **self.hyperparameters}

    def save(self, path: str | Path) -> None:
        """Write the policy (SB3's zip), the configuration, the action map and the frozen observation
        statistics (JSON: no pickle, so loading a folder cannot run code)."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        self._model.save(path / f"{self.name}.zip")
        (path / "config.json").write_text(json.dumps(self._config(), indent=2))
        (path / "actions.json").write_text(json.dumps(self.actions.to_dict() if self.actions else None))
        rms = self._obs_rms
        stats = None if rms is None else {"mean": rms.mean.tolist(), "var": rms.var.tolist(), "count": float(rms.count)}
        (path / "obs_rms.json").write_text(json.dumps(stats))

    @classmethod
    def load(cls, path: str | Path):
        """The agent :meth:`save` wrote in ``path``; a missing or damaged file is a ValueError naming it."""
        import stable_baselines3
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        path = Path(path)

        def doc(name: str):
            try:
                return json.loads((path / name).read_text())
            except (OSError, UnicodeDecodeError, ValueError) as exc:
                raise ValueError(f"{path / name}: not part of a saved {cls.name} agent ({exc})") from None

        def built(name: str, make):
            try:
                return make(doc(name))
            except (TypeError, KeyError, ValueError, AttributeError) as exc:
                raise ValueError(f"{path / name}: a damaged saved {cls.name} agent ({exc})") from None

        def statistics(stats):
            if stats is None:
                return None
            rms = RunningMeanStd(shape=(len(stats["mean"]),))
            rms.mean, rms.var = np.asarray(stats["mean"], float), np.asarray(stats["var"], float)
            rms.count = float(stats["count"])
            if rms.mean.shape != rms.var.shape or not (np.all(np.isfinite(rms.mean)) and np.all(rms.var >= 0)):
                raise ValueError("observation statistics are not finite means and non-negative variances")
            return rms

        agent = built("config.json", lambda config: cls(**config))
        agent.actions = built("actions.json", lambda a: ActionMap(**a) if a else None)
        agent._obs_rms = built("obs_rms.json", statistics)
        try:
            agent._model = getattr(stable_baselines3, cls.algorithm).load(path / f"{cls.name}.zip", device="cpu")
        except Exception as exc:  # SB3 raises whatever its zip reader meets
            raise ValueError(f"{path / (cls.name + '.zip')}: not a saved {cls.algorithm} policy ({exc})") from None
        return agent


#: Hidden layers of the SAC and DDPG networks, as TD3's (baselines/td3.py): sized for a 4-number
#: observation and one action (SB3's defaults, [256, 256] and [400, 300], were sized for MuJoCo
#: locomotion and make the learner, not the physics, bound a leaderboard's time).
SMALL_NET = [64, 64]


class SACAgent(SB3Agent):
    """SAC with SB3's defaults but the network (:data:`SMALL_NET`)."""

    name, algorithm = "sac", "SAC"

    def _algorithm_kwargs(self, venv, seed):
        return {"policy_kwargs": {"net_arch": SMALL_NET}, **self.hyperparameters}


class PPOAgent(SB3Agent):
    """PPO with ``n_steps`` capped by the budget, so a small budget still completes one update."""

    name, algorithm = "ppo", "PPO"

    def train(self, env_factory, budget_steps: int, seed: int = 0, progress: bool = False, **checkpointing):
        if "n_steps" not in self.hyperparameters:
            n = int(min(2048, max(64, budget_steps)))
            self._budget_kwargs = {"n_steps": n, "batch_size": min(64, n)}
        return super().train(env_factory, budget_steps, seed, progress, **checkpointing)

    def _algorithm_kwargs(self, venv, seed):
        return {**getattr(self, "_budget_kwargs", {}), **self.hyperparameters}


class DDPGAgent(SB3Agent):
    """DDPG with Gaussian exploration noise σ = 0.1 (SB3 adds none by default) and :data:`SMALL_NET`."""

    name, algorithm = "ddpg", "DDPG"

    def _algorithm_kwargs(self, venv, seed):
        from stable_baselines3.common.noise import NormalActionNoise

        n = venv.action_space.shape[0]
        return {"action_noise": NormalActionNoise(np.zeros(n), 0.1 * np.ones(n)),
                "policy_kwargs": {"net_arch": SMALL_NET}, **self.hyperparameters}
