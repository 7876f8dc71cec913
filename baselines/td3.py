"""TD3 baseline (stable-baselines3) with the iCPG paper's hyperparameters (Sec. IV).

Paper: seed 10, 64 random start steps, Gaussian exploration noise σ = 0.1, batch 512, γ = 0.99,
τ = 0.005, target policy noise 0.2, policy delay 2. Everything the paper does not name keeps
stable-baselines3's default (learning rate 1e-3, networks [400, 300], target noise clip 0.5, one
gradient step per env step). Observations are standardized with SB3's ``VecNormalize`` running
statistics (frozen after training), since E spans 1–100 J across users while ω spans ~1 rad/s.

torch is imported only when an agent is trained or loaded, and runs on one thread by default:
on this 2-core class of machine a small MLP trains fastest single-threaded.
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from exo_hri_bench.validation import require_in_range, require_nonnegative, require_positive


@dataclass(frozen=True)
class TD3Config:
    """Hyperparameters; defaults are the paper's where it gives them."""

    seed: int = 10
    learning_starts: int = 64
    action_noise_sigma: float = 0.1
    batch_size: int = 512
    gamma: float = 0.99
    tau: float = 0.005
    target_policy_noise: float = 0.2
    policy_delay: int = 2
    learning_rate: float = 1e-3
    normalize_observations: bool = True
    torch_threads: int = 1

    def __post_init__(self) -> None:
        require_nonnegative(self, "learning_starts", "action_noise_sigma", "target_policy_noise")
        require_positive(self, "batch_size", "policy_delay", "learning_rate", "torch_threads")
        require_in_range(self, "gamma", 0.0, 1.0)
        require_in_range(self, "tau", 0.0, 1.0)


class TD3Agent:
    """Train on an env factory within a step budget; act deterministically afterwards."""

    name = "td3"

    def __init__(self, config: TD3Config | None = None) -> None:
        self.config = config or TD3Config()
        self._model = None
        self._obs_rms = None  # VecNormalize statistics, frozen after training

    def train(self, env_factory: Callable[[], object], steps: int, progress: bool = False) -> TD3Agent:
        import torch
        from stable_baselines3 import TD3
        from stable_baselines3.common.noise import NormalActionNoise
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        c = self.config
        torch.set_num_threads(c.torch_threads)
        venv = DummyVecEnv([env_factory])
        if c.normalize_observations:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        venv.seed(c.seed)
        n_act = venv.action_space.shape[0]
        self._model = TD3(
            "MlpPolicy",
            venv,
            learning_rate=c.learning_rate,
            learning_starts=c.learning_starts,
            batch_size=c.batch_size,
            gamma=c.gamma,
            tau=c.tau,
            policy_delay=c.policy_delay,
            target_policy_noise=c.target_policy_noise,
            action_noise=NormalActionNoise(np.zeros(n_act), c.action_noise_sigma * np.ones(n_act)),
            seed=c.seed,
            verbose=0,
            device="cpu",
        )
        self._model.learn(total_timesteps=int(steps), progress_bar=progress)
        if c.normalize_observations:
            self._obs_rms = venv.obs_rms
        return self

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        if self._obs_rms is None:
            return obs
        eps, clip = 1e-8, 10.0  # VecNormalize's defaults
        return np.clip((obs - self._obs_rms.mean) / np.sqrt(self._obs_rms.var + eps), -clip, clip)

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._model is None:
            raise RuntimeError("TD3Agent.act called before train() or load()")
        action, _ = self._model.predict(self._normalize(np.asarray(obs, np.float32)), deterministic=True)
        if not np.all(np.isfinite(action)):
            raise FloatingPointError(f"TD3 policy returned a non-finite action {action!r}")
        return np.asarray(action, np.float32)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        self._model.save(path / "td3.zip")
        (path / "config.json").write_text(json.dumps(asdict(self.config), indent=2))
        with open(path / "obs_rms.pkl", "wb") as f:
            pickle.dump(self._obs_rms, f)

    @classmethod
    def load(cls, path: str | Path) -> TD3Agent:
        from stable_baselines3 import TD3

        path = Path(path)
        agent = cls(TD3Config(**json.loads((path / "config.json").read_text())))
        agent._model = TD3.load(path / "td3.zip", device="cpu")
        with open(path / "obs_rms.pkl", "rb") as f:
            agent._obs_rms = pickle.load(f)
        return agent
