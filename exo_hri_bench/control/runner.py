"""The one episode loop, :func:`run_episode`, for a Gymnasium env or an
:class:`~exo_hri_bench.control.episode.Episode`, and the :class:`Observer` hooks that watch it (timing,
monitoring, recording, traces), in place of patched methods. Importing it loads no simulator."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Observer(Protocol):
    """What watches an episode. Every hook is optional: an observer defines the ones it needs.

    * ``on_reset(obs, info)`` — an episode began (:func:`run_episode`);
    * ``on_period(episode, period)`` — the controller lived one period (:class:`~exo_hri_bench.control.
      controller.Period`: its plan, the samples, the estimates, its wall times); an Episode run
      directly shows its warm-up's periods too, an env only those of its agent steps;
    * ``on_step(obs, reward, info)`` — an agent step ended (:func:`run_episode`);
    * ``on_episode(info)`` — the episode ended; ``info`` is the last step's (:func:`run_episode`).
    """


@dataclass
class EpisodeResult:
    """What :func:`run_episode` returns: the summed reward, the agent steps taken, and the last step's
    info (at an episode's end, ``info["episode_metrics"]`` for an env)."""

    total_reward: float
    steps: int
    info: dict


def run_episode(env, policy, seed: int | None = None, options: dict | None = None, observers=(),
                max_steps: int | None = None) -> EpisodeResult:
    """Run one episode of ``env`` — a Gymnasium env, or an :class:`Episode` — with ``policy(obs, info)``
    choosing each action (for an :class:`Episode`, E_eff in J), until it ends or ``max_steps`` agent
    steps were taken; ``observers`` (:class:`Observer`) see it.

    A Gymnasium env is reset with ``seed`` and ``options``; an Episode with the generator
    ``numpy.random.default_rng(seed)`` and ``options`` as its :meth:`Episode.reset`'s arguments
    (``schedule``, ``segment_s``, ``band_rad_s``). An env built on an Episode (``env.unwrapped.episode``
    after its reset) lets the observers' ``on_period`` see each period.
    """
    hooks = {name: [getattr(o, name) for o in observers if hasattr(o, name)]
             for name in ("on_reset", "on_step", "on_episode")}
    from exo_hri_bench.control.episode import Episode

    direct = isinstance(env, Episode)
    watched = any(hasattr(o, "on_period") for o in observers)
    if direct:
        opts = dict(options or {})
        episode = env
        if watched:
            episode.observe(observers)
        obs = env.reset(opts.pop("schedule"), opts.pop("segment_s"), np.random.default_rng(seed), **opts)
        info = env.info()
    else:
        obs, info = env.reset(seed=seed, options=options)
        episode = getattr(env.unwrapped, "episode", None)
        watched = watched and episode is not None
        if watched:
            episode.observe(observers)
    for hook in hooks["on_reset"]:
        hook(obs, info)
    total, steps, done = 0.0, 0, False
    try:
        while not done and (max_steps is None or steps < max_steps):
            if direct:
                obs, _, info, done = env.step(policy(obs, info))
                reward = env.reward
                if done:
                    info["episode_metrics"] = env.episode_metrics()
            else:
                obs, reward, terminated, truncated, info = env.step(policy(obs, info))
                done = terminated or truncated
            total += reward
            steps += 1
            for hook in hooks["on_step"]:
                hook(obs, reward, info)
    finally:
        if watched:
            episode.observe(())
    for hook in hooks["on_episode"]:
        hook(info)
    return EpisodeResult(total, steps, info)


class Trace:
    """An observer that keeps the reset's info (:attr:`first`) and, per agent step, ``info[key]`` for
    each of ``keys`` (:attr:`series`, lists)."""

    def __init__(self, keys: tuple[str, ...] = ()) -> None:
        self.keys = tuple(keys)
        self.first: dict = {}
        self.series: dict[str, list] = {k: [] for k in self.keys}

    def on_reset(self, obs, info) -> None:
        self.first = info
        self.series = {k: [] for k in self.keys}

    def on_step(self, obs, reward, info) -> None:
        for k in self.keys:
            self.series[k].append(info[k])
