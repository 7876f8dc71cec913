"""A leaderboard's statistics with the training run as the unit, from rliable.

A learner varies by its training run far more than by the episodes it is scored on, so nothing here
resamples episodes: a cell (one agent, task and seed) becomes one number per held-out user, the mean
over its episodes of that user, and the *run matrix* of a row is those numbers, seeds × users.
Intervals are rliable's stratified bootstrap over that matrix — seeds resampled within each user (the
held-out users are fixed, so they are strata, not draws) — with a seeded generator, so the same cells
give the same interval. Across tasks, runs × tasks matrices of scores normalized between the random
policy (0) and the oracle (1) give rliable's IQM, mean, median and optimality gap, the probability of
improvement of one agent over another, and performance profiles (Agarwal et al., "Deep RL at the
Edge of the Statistical Precipice", NeurIPS 2021).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

#: Bootstrap replications of every interval, and its coverage; the probability of improvement's
#: (a Mann–Whitney statistic per replication, about a millisecond each) uses fewer.
REPS = 2000
IMPROVEMENT_REPS = 500
CONFIDENCE = 0.95
#: The thresholds of a performance profile (normalized score).
PROFILE_TAUS = tuple(float(x) for x in np.linspace(0.0, 1.0, 21))


def _rng(seed: int) -> np.random.RandomState:
    return np.random.RandomState(seed)  # rliable (through arch) takes a legacy RandomState


def run_matrix(cells: list[dict], metric: str, strata: list) -> np.ndarray:
    """Seeds × strata: per successful cell (in the given order) and held-out user, the mean of
    ``metric`` over the cell's episodes of that user (NaN where none has a value)."""
    out = np.full((len(cells), len(strata)), np.nan)
    for i, cell in enumerate(cells):
        for j, user in enumerate(strata):
            vals = [e.get(metric) for e in cell["episodes"] if e.get("user_index") == user]
            vals = [float(v) for v in vals if isinstance(v, int | float) and not isinstance(v, bool)
                    and np.isfinite(v)]
            if vals:
                out[i, j] = float(np.mean(vals))
    return out


def _interval(data, func, reps: int, seed: int) -> np.ndarray:
    """rliable's stratified-bootstrap interval, (2, k): ``func`` of ``data`` (a run matrix, or a list of
    them for a function of several) returns k values."""
    import warnings

    from rliable import library as rly

    # rliable's StratifiedBootstrap draws its indices from numpy's global generator (np.random.choice),
    # whatever random_state says: seed that, and give the caller's state back afterwards
    state = np.random.get_state()  # noqa: NPY002  (the legacy global generator is what rliable draws from)
    np.random.seed(seed)  # noqa: NPY002
    try:
        with warnings.catch_warnings():  # arch's notice that it will move from RandomState to Generator
            warnings.simplefilter("ignore", FutureWarning)
            _, ci = rly.get_interval_estimates({"x": data}, func, reps=reps, confidence_interval_size=CONFIDENCE,
                                               random_state=_rng(seed))
    finally:
        np.random.set_state(state)  # noqa: NPY002
    return np.asarray(ci["x"], float)


def estimate(matrix: np.ndarray, func: Callable[[np.ndarray], float] = np.mean, seed: int = 0
             ) -> tuple[float | None, float | None, float | None]:
    """``func`` of a run matrix with its 95 % stratified-bootstrap interval (rliable); an interval of
    one run is that run's value; None where the matrix has a missing value."""
    m = np.asarray(matrix, float)
    if m.size == 0 or np.isnan(m).any():
        return None, None, None
    value = float(func(m))
    if m.shape[0] < 2 or np.all(m == m[0]):
        return value, value, value
    ci = _interval(m, lambda x: np.array([func(x)]), REPS, seed)
    return value, float(ci[0, 0]), float(ci[1, 0])


def estimate_means(matrices: list[np.ndarray], seed: int = 0) -> list[tuple[float | None, float | None, float | None]]:
    """:func:`estimate` of the mean of several run matrices of the same runs and strata (one row's
    metrics) in one bootstrap, so they share its resamples; a matrix with a missing value gets Nones."""
    good = [i for i, m in enumerate(matrices) if m.size and not np.isnan(m).any()]
    out: list[tuple[float | None, float | None, float | None]] = [(None, None, None)] * len(matrices)
    if not good:
        return out
    stack = np.stack([matrices[i] for i in good], axis=2)
    means = stack.mean(axis=(0, 1))
    if stack.shape[0] < 2:
        ci = np.stack([means, means])
    else:
        ci = _interval(stack, lambda x: np.mean(x, axis=(0, 1)), REPS, seed)
    for k, i in enumerate(good):
        lo, hi = (float(means[k]), float(means[k])) if np.all(stack[:, :, k] == stack[0, 0, k]) else \
            (float(ci[0, k]), float(ci[1, k]))
        out[i] = (float(means[k]), lo, hi)
    return out


def improvement(x: np.ndarray, y: np.ndarray, seed: int = 0) -> tuple[float | None, float | None, float | None]:
    """P(X > Y): the probability that a run of X scores above a run of Y, averaged over the columns
    (strata: tasks; rliable's, a Mann–Whitney statistic), with its stratified-bootstrap interval.
    On one task a run's score is its mean over the held-out users (one column)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size == 0 or y.size == 0 or np.isnan(x).any() or np.isnan(y).any() or x.shape[1] != y.shape[1]:
        return None, None, None
    from rliable import metrics

    value = float(metrics.probability_of_improvement(x, y))
    if min(x.shape[0], y.shape[0]) < 2:
        return value, value, value
    ci = _interval([x, y], lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), IMPROVEMENT_REPS, seed)
    return value, float(ci[0, 0]), float(ci[1, 0])


#: rliable's aggregates of normalized runs × tasks.
def _aggregates() -> dict[str, Callable[[np.ndarray], float]]:
    from rliable import metrics

    return {"iqm": metrics.aggregate_iqm, "mean": metrics.aggregate_mean, "median": metrics.aggregate_median,
            "optimality_gap": metrics.aggregate_optimality_gap}


def aggregate_across_tasks(normalized: Mapping[str, np.ndarray], seed: int = 0) -> dict[str, dict]:
    """Per agent: IQM, mean, median and optimality gap (to the oracle's 1) of its normalized
    runs × tasks, each with its 95 % stratified-bootstrap interval, and its performance profile
    (the fraction of runs above each threshold of :data:`PROFILE_TAUS`, with intervals)."""
    out: dict[str, dict] = {}
    funcs = _aggregates()
    taus = np.asarray(PROFILE_TAUS)
    for i, (agent, m) in enumerate(normalized.items()):
        m = np.asarray(m, float)
        if m.size == 0 or np.isnan(m).any():
            continue
        row: dict[str, object] = {"runs": int(m.shape[0]), "tasks": int(m.shape[1])}
        def all_of(x: np.ndarray) -> np.ndarray:
            return np.array([fn(x) for fn in funcs.values()])

        values = all_of(m)
        ci = _interval(m, all_of, REPS, seed + 10 * i) if m.shape[0] >= 2 else np.stack([values, values])
        for j, name in enumerate(funcs):
            row[name], row[f"{name}_ci"] = float(values[j]), [float(ci[0, j]), float(ci[1, j])]

        def profile(x: np.ndarray) -> np.ndarray:
            return np.array([np.mean(x > t) for t in taus])

        if m.shape[0] >= 2:
            row["profile"] = profile(m).tolist()
            row["profile_ci"] = _interval(m, profile, REPS, seed + 10 * i + 9).tolist()
        else:
            row["profile"], row["profile_ci"] = profile(m).tolist(), [profile(m).tolist()] * 2
        out[agent] = row
    return out
