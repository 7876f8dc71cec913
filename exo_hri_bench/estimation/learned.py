"""A learned interaction-torque estimator behind the same interface, as in the ACPG papers (NARX).

Features per sample: the causal filter's (q, q̇, q̈) of the exo model and the measured motor torque,
at the current sample and ``lags`` earlier ones (a NARX regressor); target: the interaction torque
on the four exo joints. A small MLP (torch, trained on simulated trials of *training* users, never
the benchmark's) maps features to torque. Inference runs in numpy on the exported weights, so a
trained estimator needs no torch and stays cheap at 200 Hz; torch is imported only by :meth:`fit`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from exo_hri_bench.estimation.exo_dynamics import ExoDynamics
from exo_hri_bench.estimation.inverse_dynamics import Estimate, InverseDynamicsEstimator
from exo_hri_bench.estimation.sensors import SensorConfig, SensorSample


@dataclass(frozen=True)
class LearnedConfig:
    lags: tuple[int, ...] = (0, 2, 4)
    hidden: tuple[int, ...] = (64, 64)
    epochs: int = 400
    learning_rate: float = 3e-3
    seed: int = 0


class LearnedEstimator:
    """MLP on filtered sensor features; ``update`` has the inverse-dynamics estimator's contract."""

    name = "learned"

    def __init__(self, dynamics: ExoDynamics, sensors: SensorConfig, config: LearnedConfig | None = None) -> None:
        self.config = config or LearnedConfig()
        self._front = InverseDynamicsEstimator(dynamics, sensors)
        self._weights: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._norm = None
        self.reset()

    def reset(self) -> None:
        self._front.reset()
        depth = max(self.config.lags) + 1
        self._history: deque[np.ndarray] = deque(maxlen=depth)
        self._energy = np.zeros(4)
        self._last_power = np.zeros(4)
        self._t: float | None = None

    def _features(self, sample: SensorSample) -> tuple[np.ndarray, Estimate]:
        est = self._front.update(sample)
        self._history.append(np.concatenate([self._front.last_state, sample.motor_torque]))
        while len(self._history) < self._history.maxlen:
            self._history.appendleft(self._history[0])
        h = self._history
        return np.concatenate([h[-1 - lag] for lag in self.config.lags]), est

    def update(self, sample: SensorSample) -> Estimate:
        if self._weights is None:
            raise RuntimeError("LearnedEstimator.update before fit()")
        x, front = self._features(sample)
        mu_x, sd_x, mu_y, sd_y = self._norm
        h = (x - mu_x) / sd_x
        for k, (w, b) in enumerate(self._weights):
            h = h @ w + b
            if k < len(self._weights) - 1:
                h = np.tanh(h)
        tau = h * sd_y + mu_y
        power = tau * front.velocity
        if self._t is not None:
            self._energy = self._energy + (power + self._last_power) * (0.5 * (sample.t - self._t))
        self._t, self._last_power = sample.t, power
        return Estimate(sample.t, tau, front.velocity, self._energy)

    def fit(self, streams: list[tuple[list[SensorSample], np.ndarray]]) -> dict:
        """Train on ``(samples, true torques)`` streams; returns the final training loss."""
        import torch

        X, Y = [], []
        for samples, truth in streams:
            self.reset()
            for s, y in zip(samples, truth, strict=True):
                X.append(self._features(s)[0])
                Y.append(y)
        X, Y = np.array(X), np.array(Y)
        mu_x, sd_x = X.mean(0), X.std(0) + 1e-8
        mu_y, sd_y = Y.mean(0), Y.std(0) + 1e-8
        self._norm = (mu_x, sd_x, mu_y, sd_y)
        torch.manual_seed(self.config.seed)
        sizes = [X.shape[1], *self.config.hidden, Y.shape[1]]
        layers: list = []
        for i in range(len(sizes) - 1):
            layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
            if i < len(sizes) - 2:
                layers.append(torch.nn.Tanh())
        net = torch.nn.Sequential(*layers).double()
        xt = torch.from_numpy((X - mu_x) / sd_x)
        yt = torch.from_numpy((Y - mu_y) / sd_y)
        opt = torch.optim.Adam(net.parameters(), lr=self.config.learning_rate)
        for _ in range(self.config.epochs):  # full-batch: a few thousand samples
            opt.zero_grad()
            loss = torch.mean((net(xt) - yt) ** 2)
            loss.backward()
            opt.step()
        self._weights = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                         for m in net if isinstance(m, torch.nn.Linear)]
        self.reset()
        return {"train_loss": float(loss.item()), "n_samples": len(X)}
