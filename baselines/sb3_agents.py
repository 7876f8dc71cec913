"""stable-baselines3 agents behind the Agent protocol: one wrapper, one small class per algorithm.

Observations are standardized with SB3's ``VecNormalize`` running statistics, frozen after training
(E spans 1–100 J across users while ω spans ~1 rad/s). torch is imported only when an agent trains
or loads, on one thread by default: on this 2-core class of machine a small MLP trains fastest
single-threaded. Hyperparameters are SB3's defaults unless a subclass says otherwise (TD3: the
paper's, ``baselines/td3.py``).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np


class SB3Agent:
    """Train an SB3 algorithm on an env factory within a step budget; act deterministically after."""

    name = "sb3"
    privileged = False
    algorithm = ""  # attribute of stable_baselines3

    def __init__(self, normalize_observations: bool = True, torch_threads: int = 1, **hyperparameters: Any) -> None:
        self.normalize_observations = bool(normalize_observations)
        self.torch_threads = int(torch_threads)
        self.hyperparameters = dict(hyperparameters)
        self._model = None
        self._obs_rms = None

    def _algorithm_kwargs(self, venv, seed: int) -> dict[str, Any]:
        return dict(self.hyperparameters)

    def train(self, env_factory, budget_steps: int, seed: int = 0, progress: bool = False):
        import stable_baselines3
        import torch
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        torch.set_num_threads(self.torch_threads)
        venv = DummyVecEnv([env_factory])
        if self.normalize_observations:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        venv.seed(seed)
        algo = getattr(stable_baselines3, self.algorithm)
        self._model = algo("MlpPolicy", venv, seed=seed, verbose=0, device="cpu",
                           **self._algorithm_kwargs(venv, seed))
        self._model.learn(total_timesteps=int(budget_steps), progress_bar=progress)
        if self.normalize_observations:
            self._obs_rms = venv.obs_rms
        return self

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        if self._obs_rms is None:
            return obs
        eps, clip = 1e-8, 10.0  # VecNormalize's defaults
        return np.clip((obs - self._obs_rms.mean) / np.sqrt(self._obs_rms.var + eps), -clip, clip)

    def act(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        if self._model is None:
            raise RuntimeError(f"{type(self).__name__}.act called before train() or load()")
        action, _ = self._model.predict(self._normalize(np.asarray(obs, np.float32)), deterministic=True)
        if not np.all(np.isfinite(action)):
            raise FloatingPointError(f"{self.name} policy returned a non-finite action {action!r}")
        return np.asarray(action, np.float32).reshape(-1)

    def _config(self) -> dict[str, Any]:
        return {"normalize_observations": self.normalize_observations, "torch_threads": self.torch_threads,
                **self.hyperparameters}

    def save(self, path: str | Path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        self._model.save(path / f"{self.name}.zip")
        (path / "config.json").write_text(json.dumps(self._config(), indent=2))
        with open(path / "obs_rms.pkl", "wb") as f:
            pickle.dump(self._obs_rms, f)

    @classmethod
    def load(cls, path: str | Path):
        import stable_baselines3

        path = Path(path)
        agent = cls(**json.loads((path / "config.json").read_text()))
        agent._model = getattr(stable_baselines3, cls.algorithm).load(path / f"{cls.name}.zip", device="cpu")
        with open(path / "obs_rms.pkl", "rb") as f:
            agent._obs_rms = pickle.load(f)
        return agent


class SACAgent(SB3Agent):
    name, algorithm = "sac", "SAC"


class PPOAgent(SB3Agent):
    """PPO with ``n_steps`` capped by the budget, so a small budget still completes one update."""

    name, algorithm = "ppo", "PPO"

    def train(self, env_factory, budget_steps: int, seed: int = 0, progress: bool = False):
        if "n_steps" not in self.hyperparameters:
            n = int(min(2048, max(64, budget_steps)))
            self._budget_kwargs = {"n_steps": n, "batch_size": min(64, n)}
        return super().train(env_factory, budget_steps, seed, progress)

    def _algorithm_kwargs(self, venv, seed):
        return {**getattr(self, "_budget_kwargs", {}), **self.hyperparameters}


class DDPGAgent(SB3Agent):
    """DDPG with Gaussian exploration noise σ = 0.1 (SB3 adds none by default)."""

    name, algorithm = "ddpg", "DDPG"

    def _algorithm_kwargs(self, venv, seed):
        from stable_baselines3.common.noise import NormalActionNoise

        n = venv.action_space.shape[0]
        return {"action_noise": NormalActionNoise(np.zeros(n), 0.1 * np.ones(n)), **self.hyperparameters}
