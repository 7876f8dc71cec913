"""TD3 baseline (stable-baselines3) with the iCPG paper's hyperparameters (Sec. IV).

Paper: seed 10, 64 random start steps, Gaussian exploration noise σ = 0.1, batch 512, γ = 0.99,
τ = 0.005, target policy noise 0.2, policy delay 2. The paper gives no network size; ours is two
hidden layers of 64 for actor and critics, sized for a 4-number observation and 1 action (SB3's
default for TD3, [400, 300], was sized for MuJoCo locomotion's tens of inputs and trains several times
slower on the reduced env). Everything else the
paper does not name keeps stable-baselines3's default (learning rate 1e-3, target noise clip 0.5,
one gradient step per env step). Observation standardization and threading:
:mod:`baselines.sb3_agents`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, fields

import numpy as np

from baselines.sb3_agents import RESIDUAL_J, SB3Agent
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
    #: Hidden layer widths of the actor and of each critic (not in the paper; see the module docstring).
    net_arch: tuple[int, ...] = (64, 64)
    #: The action as a correction around the ACPG, E_eff = E + a · residual_j (J), from a policy that
    #: starts at the ACPG (:mod:`baselines.sb3_agents`); ``None``: the action is E_eff itself.
    residual_j: float | None = RESIDUAL_J
    #: Privileged diagnostics, off by default (:mod:`baselines.sb3_agents`): train on the tracking
    #: reward, or also see ω_d − ω.
    training_reward: str = "task"
    observe_desired: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.net_arch, tuple | list) and 1 <= len(self.net_arch) <= 8
                and all(isinstance(w, int) and 1 <= w <= 4096 for w in self.net_arch)):
            from exo_hri_bench.validation import ConfigError

            raise ConfigError(f"TD3Config.net_arch must be 1 to 8 layer widths in [1, 4096] (got {self.net_arch!r})")
        object.__setattr__(self, "net_arch", tuple(self.net_arch))  # a saved config's JSON list
        require_nonnegative(self, "learning_starts", "action_noise_sigma", "target_policy_noise")
        require_positive(self, "batch_size", "policy_delay", "learning_rate", "torch_threads")
        require_in_range(self, "gamma", 0.0, 1.0)
        require_in_range(self, "tau", 0.0, 1.0)


class TD3Agent(SB3Agent):
    """TD3 with :class:`TD3Config`; ``train``'s seed overrides the config's when given."""

    name, algorithm = "td3", "TD3"

    def __init__(self, config: TD3Config | None = None, **overrides) -> None:
        names = {f.name for f in fields(TD3Config)}
        self.config = config or TD3Config(**{k: v for k, v in overrides.items() if k in names})
        c = self.config
        super().__init__(c.normalize_observations, c.torch_threads, c.residual_j, c.training_reward, c.observe_desired)

    def _algorithm_kwargs(self, venv, seed):
        from stable_baselines3.common.noise import NormalActionNoise

        c, n = self.config, venv.action_space.shape[0]
        return dict(learning_rate=c.learning_rate, learning_starts=c.learning_starts, batch_size=c.batch_size,
                    gamma=c.gamma, tau=c.tau, policy_delay=c.policy_delay, target_policy_noise=c.target_policy_noise,
                    action_noise=NormalActionNoise(np.zeros(n), c.action_noise_sigma * np.ones(n)),
                    policy_kwargs={"net_arch": list(c.net_arch)})

    def train(self, env_factory: Callable[[], object], budget_steps: int, seed: int | None = None,
              progress: bool = False, **checkpointing) -> TD3Agent:
        return super().train(env_factory, budget_steps, self.config.seed if seed is None else seed, progress,
                             **checkpointing)

    def _config(self):
        return asdict(self.config)
