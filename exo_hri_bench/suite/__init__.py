"""dm_control-style loader for the benchmark's physics tasks.

>>> from exo_hri_bench import suite
>>> env = suite.load("indego", "weak_muscle", task_kwargs={"random": 0})
>>> ts = env.reset()

``ALL_TASKS`` lists every (domain, task) pair and ``BENCHMARK_TASKS`` those of the leaderboards, as
in ``dm_control.suite``.
"""

from __future__ import annotations

from exo_hri_bench import model as _model  # noqa: F401  (picks the GL backend before dm_control loads)
from exo_hri_bench.suite import indego

_DOMAINS = {"indego": indego}

ALL_TASKS: tuple[tuple[str, str], ...] = tuple((d, t) for d, mod in _DOMAINS.items() for t in mod.TASKS)
BENCHMARK_TASKS: tuple[tuple[str, str], ...] = tuple((d, t) for d, mod in _DOMAINS.items() for t in mod.BENCHMARKING)


def load(domain_name: str, task_name: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None) -> indego.IndegoEnvironment:
    """The environment of ``task_name`` in ``domain_name``; unknown names list the valid ones.

    ``task_kwargs`` go to :class:`~exo_hri_bench.suite.indego.IndegoTask` (``split``, ``action_mode``,
    ``observation_mode``, ``loop``, ``reward``, ``user_index``, ``random``); ``environment_kwargs`` to
    dm_control's ``Environment`` (e.g. ``flat_observation``).
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid: {sorted(_DOMAINS)}")
    tasks = _DOMAINS[domain_name].TASKS
    if task_name not in tasks:
        raise ValueError(f"unknown task {task_name!r} in domain {domain_name!r}; valid: {sorted(tasks)}")
    return tasks[task_name](task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)


__all__ = ["ALL_TASKS", "BENCHMARK_TASKS", "load"]
