"""The personalization track: every algorithm on every held-out wearer of a task over seeds, the
best-in-hindsight reference per wearer, and the statistics (``exo-hri-bench personalize``).

The unit of an algorithm's statistics is a (seed, wearer) run of the protocol
(:func:`~exo_hri_bench.personalize.protocol.run_wearer`); intervals are rliable's stratified bootstrap
over seeds within wearers (:mod:`exo_hri_bench.leaderboard.intervals`), as on the leaderboard.

*Best in hindsight* of a wearer is the best affine rule E_eff = g·E + c of :data:`HINDSIGHT_GRID`,
picked by that wearer's own score on episodes of theirs kept for choosing, and scored on the
protocol's scoring episodes: it reads the score, so it is a bound, not a competitor. *The population
policy* is the same grid's best rule on the training wearers (scored on training-split episodes):
the same parametrisation with no trial with the wearer.
"""

from __future__ import annotations

import itertools
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from exo_hri_bench import provenance
from exo_hri_bench.io import atomic_write, jsonable

#: θ = (log₂ g, c / 100 J) of the hindsight and population grids: 6 gains × 5 offsets.
HINDSIGHT_GRID = tuple(itertools.product((-2.0, -1.0, 0.0, 1.0, 2.0, 3.0), (-0.5, 0.0, 0.3, 0.6, 1.0)))
#: The share of best-in-hindsight a method must reach, and within how many trials (the issue's target).
TARGET_SHARE, TARGET_TRIALS = 0.9, 4
POPULATION_EPISODES = 2
#: Episodes of the wearer each grid rule is scored on to choose their best in hindsight.
HINDSIGHT_EPISODES = 4


def _env(task: str, split: str):
    from exo_hri_bench.envs.indego import IndegoEnv

    return IndegoEnv(task, split=split)


def _score(env, theta, seeds, options, with_return: bool = False):
    """The mean score of rule θ over the episodes of ``seeds`` (and, ``with_return``, its mean return)."""
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.personalize.algorithms import affine

    g, c = affine(theta)
    amap = env.action_map

    def policy(obs, info):
        return amap.for_effective_energy(g * float(obs[0]) + c, float(obs[0]))

    results = [run_episode(env, policy, s, options) for s in seeds]
    score = float(np.mean([r.info["episode_metrics"]["wearer"]["score"] for r in results]))
    return (score, float(np.mean([r.total_reward for r in results]))) if with_return else score


def _hindsight_job(task: str, user: int, score_episodes: int) -> dict:
    """The wearer's best rule of the grid, chosen on episodes of their own kept for choosing, then
    scored on the protocol's scoring episodes: choosing and scoring on the same few episodes would
    credit the rule that was luckiest on them (a maximum over 30 noisy means is biased upward).

    Beside it, the rule an exhaustive search by the *deployable return* picks on the same choosing
    episodes (:data:`HINDSIGHT_EPISODES` trials of each of the 30 rules, far more walking than any
    method's K trials), scored the same way: the most an optimizer of the return over this
    parametrisation can reach, a bound on the HILO baselines that reads no score."""
    from exo_hri_bench.personalize.protocol import scoring_seeds

    env = _env(task, "test")
    options = {"user_index": user}
    choosing = list(map(int, np.random.SeedSequence([user, 3]).generate_state(HINDSIGHT_EPISODES)))
    table = {(a, b): _score(env, (a, b), choosing, options, with_return=True) for a, b in HINDSIGHT_GRID}
    best = max(table, key=lambda t: table[t][0])
    by_return = max(table, key=lambda t: table[t][1])
    scoring = scoring_seeds(user, score_episodes)
    score = _score(env, best, scoring, options)
    score_by_return = score if by_return == best else _score(env, by_return, scoring, options)
    env.close()
    return {"user_index": user, "best": score, "best_theta": list(best), "chosen_on": table[best][0],
            "by_return": score_by_return, "by_return_theta": list(by_return),
            "table": {f"{a:g},{b:g}": {"score": v[0], "return": v[1]} for (a, b), v in table.items()}}


def population_theta(task: str, seed: int) -> tuple[float, float]:
    """The grid's best rule on the training wearers (training-split episodes, score)."""
    env = _env(task, "train")
    seeds = list(map(int, np.random.SeedSequence([seed, 7]).generate_state(POPULATION_EPISODES)))
    scores = {theta: _score(env, theta, seeds, None) for theta in HINDSIGHT_GRID}
    env.close()
    return max(scores, key=scores.get)


def _one_episode_s(task: str, user: int) -> float:
    """The wall time of one ACPG episode of the task's held-out wearer (after a first, warming one)."""
    from exo_hri_bench.control.runner import run_episode

    env = _env(task, "test")
    amap = env.action_map
    policy = lambda obs, info: amap.for_gain(1.0, float(obs[0]))  # noqa: E731
    run_episode(env, policy, 0, {"user_index": user})
    t0 = time.perf_counter()
    run_episode(env, policy, 1, {"user_index": user})
    env.close()
    return time.perf_counter() - t0


def _protocol_job(task: str, name: str, user: int, seed: int, trials: int, score_episodes: int,
                  config: dict, context: dict) -> dict:
    from exo_hri_bench.personalize.protocol import run_wearer

    env = _env(task, "test")
    algorithm = make_personalizer(name, **config)
    out = run_wearer(algorithm, env, user, seed, trials, score_episodes, context)
    env.close()
    return {"agent": name, **out}


def make_personalizer(name: str, **config):
    """A registered algorithm (:data:`~exo_hri_bench.personalize.algorithms.ALGORITHMS`, or a learner
    of :data:`~exo_hri_bench.personalize.algorithms.LEARNERS`; a fine-tuned one needs ``pretrained=``,
    a folder) or ``module:Class`` (a third party's, following
    :class:`~exo_hri_bench.personalize.protocol.Personalizer`)."""
    from exo_hri_bench.personalize.algorithms import ALGORITHMS, LEARNERS

    if name in ALGORITHMS:
        return ALGORITHMS[name](**config)
    if name in LEARNERS:
        from exo_hri_bench.personalize.learners import RLPersonalizer

        algorithm, pretrained = LEARNERS[name]
        if pretrained != ("pretrained" in config):
            raise ValueError(f"{name}: " + ("needs pretrained=FOLDER (an agent pretrained on the training wearers)"
                                            if pretrained else "learns from scratch and takes no pretrained="))
        return RLPersonalizer(algorithm, name=name, **config)
    if ":" in name:
        import importlib

        module, cls = name.split(":", 1)
        obj = getattr(importlib.import_module(module), cls)(**config)
        missing = [m for m in ("start", "begin_trial", "act", "end_trial") if not callable(getattr(obj, m, None))]
        if missing:
            raise ValueError(f"{name} is not a personalization algorithm: it lacks {missing}")
        return obj
    raise ValueError(f"unknown personalization algorithm {name!r}; registered: {sorted(ALGORITHMS) + sorted(LEARNERS)} "
                     "or module:Class")


def run_track(agents: list[str], task: str, out_dir: str | Path, *, trials: int = TARGET_TRIALS, seeds: int = 3,
              score_episodes: int = 2, users: list[int] | None = None, workers: int = 2,
              pretrain_steps: int | None = None, seed_offset: int = 0) -> dict:
    """Every algorithm of ``agents`` (plus ``fixed``, the population policy, and the hindsight bound)
    on the held-out wearers of ``task``; writes ``personalize.json``, ``personalize.md`` and
    ``personalize.png`` into ``out_dir`` and returns the report. A fine-tuned learner (``*_ft``) is
    pretrained once per seed on the training wearers (``pretrain_steps``, default the board's budget),
    saved under ``out_dir/pretrained/``, and every wearer of that seed starts from a copy. The seeds
    are ``seed_offset`` … ``seed_offset + seeds − 1`` (the same wearers and scoring episodes, fresh
    trials, population draws and algorithm seeds: an attack on a row with other seeds)."""
    from exo_hri_bench.personalize.algorithms import LEARNERS
    from exo_hri_bench.personalize.learners import PRETRAIN_STEPS, pretrain
    from exo_hri_bench.specs.taskspec import load_task

    for name in agents:  # a bad name fails before any episode runs
        make_personalizer(name, **({"pretrained": "-"} if LEARNERS.get(name, ("", False))[1] else {}))
    spec = load_task(task)
    if spec.users is None:
        raise ValueError(f"task {task!r} has one user: the personalization track needs held-out wearers")
    users = list(range(len(spec.heldout_users))) if users is None else list(users)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seed_list = list(range(seed_offset, seed_offset + seeds))
    steps = PRETRAIN_STEPS if pretrain_steps is None else int(pretrain_steps)
    tuned = [n for n in agents if LEARNERS.get(n, ("", False))[1]]
    one_episode_s = _one_episode_s(task, users[0])
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        pop = {s: pool.submit(population_theta, task, s) for s in seed_list}
        pre = {(LEARNERS[n][0], s): pool.submit(pretrain, LEARNERS[n][0], task, s,
                                                out / "pretrained" / f"{LEARNERS[n][0]}_seed{s}", steps)
               for n in tuned for s in seed_list}
        hind = [pool.submit(_hindsight_job, task, u, score_episodes) for u in users]
        thetas = {s: f.result() for s, f in pop.items()}

        def job(name, u, s, config):
            context = {"population_theta": list(thetas[s])}
            return pool.submit(_protocol_job, task, name, u, s, trials, score_episodes, config, context)

        jobs = [job(n, u, s, {}) for n in agents if n not in tuned for u in users for s in seed_list]
        jobs += [job("fixed", u, s, {"theta": thetas[s]}) for u in users for s in seed_list]
        folders = {k: f.result() for k, f in pre.items()}
        jobs += [job(n, u, s, {"pretrained": folders[(LEARNERS[n][0], s)]}) for n in tuned for u in users
                 for s in seed_list]
        runs = [f.result() for f in jobs]
        hindsight = [f.result() for f in hind]
    wall_s = time.perf_counter() - t0
    episodes = (len(seed_list) * len(HINDSIGHT_GRID) * POPULATION_EPISODES
                + len(users) * len(HINDSIGHT_GRID) * HINDSIGHT_EPISODES
                + sum(score_episodes * (1 + (h["by_return_theta"] != h["best_theta"])) for h in hindsight)
                + len(runs) * (trials + (trials + 1) * score_episodes))
    report = summarize(runs, hindsight, users, seed_list, trials)
    report["cost"] = {"episodes": episodes, "wall_s": wall_s, "workers": workers, "one_episode_s": one_episode_s,
                      "episodes_per_s": episodes / wall_s, "pretrain_steps": steps if tuned else 0,
                      "pretrained_agents": len(pre),
                      # > 1: the pool runs episodes faster than one process does them one after another
                      "speedup_over_one_process": episodes * one_episode_s / wall_s}
    report.update({"task": task, "trials": trials, "seeds": seed_list, "score_episodes": score_episodes,
                   "users": users, "population_theta": {str(s): list(t) for s, t in thetas.items()},
                   "provenance": provenance.record([task])})
    atomic_write(out / "personalize.json", json.dumps(jsonable({**report, "runs": runs,
                                                                "hindsight_per_wearer": hindsight}), indent=2))
    atomic_write(out / "personalize.md", markdown(report))
    _plot(report, out / "personalize.png")
    return report


def resummarize(out_dir: str | Path) -> dict:
    """Recompute a track's statistics, page and plot from the runs its ``personalize.json`` holds (the
    episodes are not run again); the report as :func:`run_track` returns it."""
    out = Path(out_dir)
    doc = json.loads((out / "personalize.json").read_text())
    runs, hindsight = doc.pop("runs"), doc.pop("hindsight_per_wearer")
    report = {**doc, **summarize(runs, hindsight, doc["users"], doc["seeds"], doc["trials"])}
    atomic_write(out / "personalize.json", json.dumps(jsonable({**report, "runs": runs,
                                                                "hindsight_per_wearer": hindsight}), indent=2))
    atomic_write(out / "personalize.md", markdown(report))
    _plot(report, out / "personalize.png")
    return report


def summarize(runs: list[dict], hindsight: list[dict], users: list[int], seeds: list[int], trials: int) -> dict:
    """Per algorithm: the mean score after each trial with its interval over seeds within wearers
    (the wearers fixed), that mean as a share of the wearers' mean best in hindsight, per wearer the
    minutes to reach :data:`TARGET_SHARE` of their own best in hindsight, and after the last trial the
    score with its interval over wearers (each wearer's mean over seeds one draw) and the paired
    difference from the algorithm's own start — its policy before any trial, the same algorithm's
    population policy — with its interval over wearers (``vs_population``: ``apart`` when the interval
    lies above 0)."""
    from exo_hri_bench.leaderboard.intervals import estimate

    best = {(h["user_index"], s): h["best"] for h in hindsight for s in seeds}
    hind_mean = max(float(np.mean([h["best"] for h in hindsight])), 1e-9)
    by_agent: dict[str, dict] = {}
    for name in dict.fromkeys(r["agent"] for r in runs):
        mine = {(r["user_index"], r["seed"]): r for r in runs if r["agent"] == name}
        per_k, share_k = [], []
        for k in range(trials + 1):
            m = np.array([[mine[(u, s)]["scores"][k] for u in users] for s in seeds])
            per_k.append(estimate(m, seed=k))
            # the mean score over the mean best in hindsight (a per-wearer ratio explodes where a wearer's
            # best scores near 0 on the scoring episodes)
            share_k.append(estimate(m / hind_mean, seed=k))
        reach = {}
        for u in users:
            times = []
            for s in seeds:
                r = mine[(u, s)]
                hit = [k for k, v in enumerate(r["scores"]) if v >= TARGET_SHARE * best[(u, s)]]
                times.append(r["minutes"][hit[0]] if hit else None)
            reach[str(u)] = times
        last = min(TARGET_TRIALS, trials)  # (fewer trials than the target's: within those run)
        within = [all(t is not None and t <= mine[(u, s)]["minutes"][last] + 1e-9
                      for t, s in zip(reach[str(u)], seeds, strict=True)) for u in users]
        # over wearers: each wearer's mean over seeds is one draw (the users are the sample); and the
        # paired difference of the last trial's score from the algorithm's own start (its policy before
        # any trial with the wearer: the same algorithm's population policy), per wearer and seed
        per_wearer = np.array([[np.mean([mine[(u, s)]["scores"][trials] for s in seeds])] for u in users])
        diff = np.array([[np.mean([mine[(u, s)]["scores"][trials] - mine[(u, s)]["scores"][0] for s in seeds])]
                         for u in users])
        d = estimate(diff, seed=trials)
        vs = {"difference": d, "apart": d[1] is not None and d[1] > 0, "below": d[2] is not None and d[2] < 0}
        by_agent[name] = {"score": per_k, "share_of_hindsight": share_k,
                          "score_over_wearers": estimate(per_wearer, seed=trials), "vs_population": vs,
                          "minutes": [float(np.mean([mine[(u, s)]["minutes"][k] for u in users for s in seeds]))
                                      for k in range(trials + 1)],
                          "minutes_to_target": reach, "every_wearer_within_target": bool(all(within)),
                          "wearers_within_target": int(sum(within))}
    hb = np.array([[best[(u, seeds[0])] for u in users]])
    by_return = {h["user_index"]: h["by_return"] for h in hindsight}
    br = np.array([[by_return[u] for u in users]])
    return {"agents": by_agent, "hindsight": estimate(hb), "target": {"share": TARGET_SHARE, "trials": TARGET_TRIALS},
            "grid_by_return": {"score": estimate(br), "share_of_hindsight": float(br.mean() / hind_mean),
                               "wearers_at_target": int(sum(by_return[u] >= TARGET_SHARE * best[(u, seeds[0])]
                                                            for u in users))}}


def markdown(report: dict) -> str:
    """The report as a page: score after each trial [95 % interval], and the target's verdict."""
    k = report["trials"]
    lines = [f"# Personalization track: {report['task']}", "",
             f"{len(report['users'])} held-out wearers × {len(report['seeds'])} seeds; {k} trials (one episode "
             f"each); scores on {report['score_episodes']} fresh episodes per wearer after each trial. Best "
             f"in hindsight (per wearer, by its own score): {report['hindsight'][0]:.1f}.", "",
             "| algorithm | " + " | ".join(f"after {i}" for i in range(k + 1)) + " | wearers ≥ 90 % within "
             f"{TARGET_TRIALS} trials | after {k}, over wearers | after {k} − after 0, over wearers |",
             "|---|" + "---|" * (k + 4)]

    def cell(t) -> str:
        return "–" if t is None or t[0] is None else f"{t[0]:.1f} [{t[1]:.1f}, {t[2]:.1f}]"

    for name, a in report["agents"].items():
        cells = [cell(t) for t in a["score"]]
        vs = a.get("vs_population")
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {a['wearers_within_target']}/{len(report['users'])} | "
                     f"{cell(a.get('score_over_wearers'))} | {cell(vs['difference']) if vs else '–'} |")
    lines += ["", "Intervals: 95 %, rliable's stratified bootstrap; in the trial columns over seeds within "
              "wearers (the wearers fixed), in the last two over wearers (each wearer's mean over seeds one "
              "draw; the difference paired by wearer and seed). After 0 is each algorithm's policy before any trial "
              "with the wearer — its own population policy (for the HILO optimizers the grid's best rule on the "
              "training wearers, `fixed`; for a fine-tuned learner its pretrained policy)."]
    g = report.get("grid_by_return")
    if g:
        lines += ["", "Exhaustive search by the return (each wearer's 30 grid rules, "
                  f"{HINDSIGHT_EPISODES} trials each, "
                  f"the best return kept; a bound on optimizers of the return over this parametrisation): score "
                  f"{g['score'][0]:.1f}, {g['share_of_hindsight']:.0%} of best in hindsight; wearers at "
                  f"{TARGET_SHARE:.0%} of theirs: {g['wearers_at_target']}/{len(report['users'])}."]
    lines += ["", "Minutes of walking before each score: " + ", ".join(
        f"{m:.2f}" for m in next(iter(report["agents"].values()))["minutes"]) + "."]
    c = report.get("cost")
    if c:
        lines += ["", f"Cost: {c['episodes']} episodes in {c['wall_s']:.0f} s on {c['workers']} workers, "
                  f"{c['episodes_per_s']:.2f} episodes/s; one episode alone {c['one_episode_s']:.2f} s, so the pool "
                  f"ran {c['speedup_over_one_process']:.2f}× one process."]
    lines.append("")
    return "\n".join(lines)


def _plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, a in report["agents"].items():
        x = a["minutes"]
        y = [v[0] for v in a["share_of_hindsight"]]
        lo = [v[1] for v in a["share_of_hindsight"]]
        hi = [v[2] for v in a["share_of_hindsight"]]
        ax.plot(x, y, marker="o", label=name)
        ax.fill_between(x, lo, hi, alpha=0.2)
    ax.axhline(TARGET_SHARE, color="k", ls="--", lw=1)
    ax.set_xlabel("minutes of walking with the wearer")
    ax.set_ylabel("score / best in hindsight")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_board(agents: list[str], tasks: list[str], out_dir: str | Path, **track) -> dict:
    """The personalization track of the leaderboard (``leaderboard --track personalization``):
    :func:`run_track` on each task into ``out_dir/<task>/``, and one table over the tasks,
    ``out_dir/personalization.md`` (+ ``.json``): per algorithm and task, the score after the last
    trial [95 % interval], its share of best in hindsight, and the wearers at 90 % of theirs within
    :data:`TARGET_TRIALS` trials."""
    out = Path(out_dir)
    reports = {task: run_track(agents, task, out / task, **track) for task in tasks}
    return write_board(reports, out)


def write_board(reports: dict[str, dict], out_dir: str | Path) -> dict:
    """``personalization.md`` and ``.json`` in ``out_dir`` from per-task reports (:func:`run_track`'s)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = list(reports)
    rows = []
    for task, rep in reports.items():
        n = len(rep["users"])
        for name, a in rep["agents"].items():
            v, lo, hi = a["score"][-1]
            vs = a.get("vs_population")
            rows.append({"task": task, "agent": name, "trials": rep["trials"], "score": v, "score_ci_low": lo,
                         "score_ci_high": hi, "score_over_wearers": a.get("score_over_wearers"),
                         "vs_population": None if vs is None else vs["difference"],
                         "share_of_hindsight": a["share_of_hindsight"][-1][0],
                         "wearers_within_target": a["wearers_within_target"], "wearers": n})
        g = rep["grid_by_return"]
        rows.append({"task": task, "agent": "grid by return (bound)",
                     "trials": len(HINDSIGHT_GRID) * HINDSIGHT_EPISODES,
                     "score": g["score"][0], "score_ci_low": g["score"][1], "score_ci_high": g["score"][2],
                     "share_of_hindsight": g["share_of_hindsight"], "wearers_within_target": g["wearers_at_target"],
                     "wearers": n})
        h = rep["hindsight"]
        rows.append({"task": task, "agent": "best in hindsight (bound)", "trials": None, "score": h[0],
                     "score_ci_low": h[1], "score_ci_high": h[2], "share_of_hindsight": 1.0,
                     "wearers_within_target": n, "wearers": n})
    lines = ["# Leaderboard: the personalization track", "",
             "Per task, every algorithm after its trials with each held-out wearer: the mean score "
             "[95 % interval over seeds within wearers], the same over wearers, the paired difference from its own "
             "start (its policy before any trial: the same algorithm's population policy) over wearers, its "
             "share of the wearers' mean best in hindsight, and "
             f"the wearers at {TARGET_SHARE:.0%} of their own best within {TARGET_TRIALS} trials. The two bounds "
             "read more than a method may (the score; 30 rules' trials).", "",
             "| task | algorithm | trials | score | over wearers | − its own start | share of best in hindsight "
             "| wearers at 90 % |", "|---|---|---|---|---|---|---|---|"]

    def cell(t) -> str:
        return "–" if t is None or t[0] is None else f"{t[0]:.1f} [{t[1]:.1f}, {t[2]:.1f}]"

    for r in rows:
        trials = "–" if r["trials"] is None else str(r["trials"])
        lines.append(f"| {r['task']} | {r['agent']} | {trials} | {r['score']:.1f} [{r['score_ci_low']:.1f}, "
                     f"{r['score_ci_high']:.1f}] | {cell(r.get('score_over_wearers'))} | "
                     f"{cell(r.get('vs_population'))} | {r['share_of_hindsight']:.0%} | "
                     f"{r['wearers_within_target']}/{r['wearers']} |")
    board = {"rows": rows, "tasks": tasks, "provenance": provenance.record(tasks)}
    atomic_write(out / "personalization.json", json.dumps(jsonable(board), indent=2))
    atomic_write(out / "personalization.md", "\n".join(lines) + "\n")
    return board
