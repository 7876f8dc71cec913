"""Figures, written as PNG files (Agg backend): the iCPG paper's (Figs. 2–4), a physics rollout's, and
a leaderboard's."""

from __future__ import annotations

from pathlib import Path

import numpy as np

_COLORS = {"acpg": "#8c564b", "fixed_gain": "#2ca02c", "td3": "#1f77b4", "sac": "#ff7f0e", "ppo": "#9467bd",
           "ddpg": "#d62728"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_paper_figures(trajectories: dict[str, dict[str, np.ndarray]], env, out_dir: Path, caption: str = ""
                       ) -> list[Path]:
    """``energy.png`` (E and E_eff over time, Figs. 2–3) and ``frequency.png`` (ω vs ω_d, Fig. 4);
    ``caption`` (which trial and seed they show) ends each title."""
    tail = f" ({caption})" if caption else ""
    plt = _pyplot()
    out_dir = Path(out_dir)
    band = env.scenario.band_rad_s
    paths = []

    fig, ax = plt.subplots(figsize=(8, 3.5))
    for method, tr in trajectories.items():
        ax.plot(tr["t"], tr["energy"], "-.", color=_COLORS.get(method), label=f"E ({method})")
        ax.plot(tr["t"], tr["e_eff"], "-", color=_COLORS.get(method), alpha=0.8, label=f"E_eff ({method})")
    paths.append(_finish(plt, fig, ax, "energy (J)",
                         f"HRI energy and effective energy — {env.scenario.name} user{tail}",
                         out_dir / "energy.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    any_tr = next(iter(trajectories.values()))
    t, wd = any_tr["t"], any_tr["omega_d"]
    ax.fill_between(t, wd - band, wd + band, step="pre", color="0.85", label=f"band ±{band} rad/s")
    ax.step(t, wd, "k--", where="pre", lw=1, label="desired ω_d (hidden)")
    for method, tr in trajectories.items():
        ax.plot(tr["t"], tr["omega"], color=_COLORS.get(method), label=f"ω ({method})")
    paths.append(_finish(plt, fig, ax, "gait frequency (rad/s)",
                         f"Gait frequency against the hidden desired frequency — {env.scenario.name} user{tail}",
                         out_dir / "frequency.png"))
    return paths


def _finish(plt, fig, ax, ylabel: str, title: str, path: Path) -> Path:
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(plt, fig, path)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_rollout(record: dict[str, np.ndarray], band: float, out: Path, title: str) -> list[Path]:
    """``omega.png`` (ω vs ω_d with the band), ``energy.png`` (estimated and true E, E_eff) and
    ``joints.png`` (exo joint angles vs their references) of a physics episode's record."""
    plt = _pyplot()
    t, wd = record["t"], record["omega_desired"]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.fill_between(t, wd - band, wd + band, color="0.85", label="band")
    ax.plot(t, wd, "k--", lw=1, label="ω_d (hidden)")
    ax.plot(t, record["omega"], "C0", label="ω")
    paths = [_finish(plt, fig, ax, "gait frequency (rad/s)", title, out / "omega.png")]

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, record["energy"], "C0", label="E (estimated)")
    ax.plot(t, record["energy_true"], "C0:", label="E (ground truth)")
    ax.plot(t, record["e_eff"], "C3", label="E_eff (agent)")
    paths.append(_finish(plt, fig, ax, "energy (J)", title, out / "energy.png"))

    fig, axes = plt.subplots(2, 2, figsize=(9, 5), sharex=True)
    for j, (ax, name) in enumerate(zip(axes.T.ravel(), ("left hip", "right hip", "left knee", "right knee"),
                                       strict=True)):
        ax.plot(t, np.degrees(record["exo_q_ref"][:, j]), "k--", lw=1, label="reference")
        ax.plot(t, np.degrees(record["exo_q"][:, j]), "C0", lw=1, label="exo")
        ax.set(title=name, ylabel="deg")
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    paths.append(_save(plt, fig, out / "joints.png"))
    return paths


def plot_leaderboard(board: dict, results: list[dict], out: Path) -> list[str]:
    """Per task: ``omega_<task>.png`` (every agent's first evaluation episode of seed 0 against ω_d)
    and ``score_<task>.png`` (mean score with its 95 % interval; privileged rows grey), both at the
    largest budget, and with several budgets ``budget_<task>.png`` (score against training budget per
    agent). Returns the file names."""
    plt = _pyplot()
    names = []
    budgets = sorted({r.get("budget_steps") for r in board["rows"]}, key=lambda b: (b is None, b))
    top = budgets[-1]
    for task in dict.fromkeys(r["task"] for r in board["rows"]):
        fig, ax = plt.subplots(figsize=(8, 3.5))
        shown = False
        for res in results:
            c = res["cell"]
            if c["task"] == task and c["seed"] == 0 and res["trajectory"] and c.get("budget_steps") == top:
                tr = res["trajectory"]
                t = 0.1 * (np.arange(len(tr["omega"])) + 1)  # one value per 10 Hz agent step
                if not shown:
                    ax.plot(t, tr["omega_desired"], "k--", lw=1, label="ω_d (hidden)")
                    shown = True
                ax.plot(t, tr["omega"], lw=1.2, label=c["agent"])
        names.append(f"omega_{task}.png")
        _finish(plt, fig, ax, "ω (rad/s)", f"{task}: first evaluation episode, seed 0", out / names[-1])

        fig, ax = plt.subplots(figsize=(6, 3.2))
        ok = [r for r in board["rows"] if r["task"] == task and r["score_ci_low"] is not None
              and r.get("budget_steps") == top]
        x = np.arange(len(ok))
        means = np.array([r["score"] for r in ok])
        err = np.array([[m - r["score_ci_low"], r["score_ci_high"] - m] for m, r in zip(means, ok, strict=True)]).T
        ax.bar(x, means, yerr=err if len(ok) else None, capsize=4,
               color=["0.6" if r["privileged"] else "C0" for r in ok])
        ax.set_xticks(x, [r["agent"] + (" †" if r["privileged"] else "") for r in ok], rotation=30, ha="right")
        ax.set(ylabel="score (95 % CI over seeds)", title=task, ylim=(0, 100))
        names.append(f"score_{task}.png")
        _save(plt, fig, out / names[-1])
        if len(budgets) > 1:
            names.append(_plot_budgets(plt, [r for r in board["rows"] if r["task"] == task], task, out))
    return names + _plot_rliable(plt, board, out)


def _plot_rliable(plt, board: dict, out: Path) -> list[str]:
    """rliable's plots of the across-task aggregates: interval estimates (IQM, mean, median, optimality
    gap) and performance profiles, at the board's largest budget."""
    if not board.get("aggregate"):
        return []
    from rliable import plot_utils

    budget = max(board["aggregate"], key=int)
    agents = board["aggregate"][budget]["agents"]
    names = sorted(agents, key=lambda a: agents[a]["iqm"] or 0.0)
    keys = ("iqm", "mean", "median", "optimality_gap")
    point = {a: np.array([agents[a][k] for k in keys]) for a in names}
    ci = {a: np.array([agents[a][f"{k}_ci"] for k in keys]).T for a in names}
    fig, _ = plot_utils.plot_interval_estimates(point, ci, metric_names=["IQM", "Mean", "Median", "Optimality gap"],
                                                algorithms=names, xlabel="normalized score (random 0, oracle 1)")
    files = ["aggregates.png"]
    _save(plt, fig, out / files[-1])
    fig, ax = plt.subplots(figsize=(6, 3.8))
    taus = np.array(board["aggregate"][budget]["taus"])
    plot_utils.plot_performance_profiles({a: np.array(agents[a]["profile"]) for a in names}, taus,
                                         performance_profile_cis={a: np.array(agents[a]["profile_ci"]) for a in names},
                                         ax=ax, xlabel="normalized score (τ)")
    ax.legend(fontsize=7)
    files.append("profiles.png")
    _save(plt, fig, out / files[-1])
    return files


def _plot_budgets(plt, rows: list[dict], task: str, out: Path) -> str:
    """Score (95 % CI band) against training budget, one line per agent."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for agent in dict.fromkeys(r["agent"] for r in rows):
        mine = [r for r in rows if r["agent"] == agent and r["score"] is not None]
        if not mine:
            continue
        pts = sorted((r["budget_steps"], r["score"], r["score_ci_low"], r["score_ci_high"]) for r in mine)
        b, m, lo, hi = (np.array(v, float) for v in zip(*pts, strict=True))
        (line,) = ax.plot(b, m, marker="o", label=agent + (" †" if mine[0]["privileged"] else ""))
        ax.fill_between(b, lo, hi, color=line.get_color(), alpha=0.15)
    if len({r["budget_steps"] for r in rows}) > 1 and min(r["budget_steps"] for r in rows) > 0:
        ax.set_xscale("log")
    ax.set(xlabel="training budget (env steps)", ylabel="score (95 % CI)", title=f"{task}: score vs budget",
           ylim=(0, 100))
    ax.legend(fontsize=7, ncol=2)
    name = f"budget_{task}.png"
    _save(plt, fig, out / name)
    return name


def plot_learning_curve(curve: dict, path: Path) -> Path:
    """``learning_curve.png`` of :func:`exo_hri_bench.learning_curve.curve_of`: iae_reduction and
    score against training episodes per learner (median or mean over seeds, 95 % interval band),
    with the ACPG, the fixed gain and the strong claim's 0.65 as horizontal lines."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, key, centre in ((axes[0], "iae_reduction", "median"), (axes[1], "score", "mean")):
        for name, points in curve["learners"].items():
            pts = [(int(n), p[key][centre], p[key]["ci_low"], p[key]["ci_high"]) for n, p in points.items()
                   if p[key][centre] is not None]
            if not pts:
                continue
            n, m, lo, hi = (np.array(v, float) for v in zip(*sorted(pts), strict=True))
            (line,) = ax.plot(n, m, marker="o", color=_COLORS.get(name), label=name)
            ax.fill_between(n, lo, hi, color=line.get_color(), alpha=0.15)
        for ref in ("acpg", "fixed_gain"):
            v = curve[ref][key] if key == "iae_reduction" else curve[ref][key]["mean"]
            if v is not None:
                ax.axhline(v, ls="--", lw=1, color=_COLORS.get(ref), label=ref)
        if key == "iae_reduction" and curve["scenario"] == "strong":
            ax.axhline(0.65, ls=":", color="k", lw=1, label="paper's claim (0.65)")
        if len(curve["budgets_episodes"]) > 1:
            ax.set_xscale("log")
        ax.set(xlabel="training episodes (300 steps)", ylabel=f"{key} (95 % CI)",
               title=f"{curve['scenario']} user: {key} vs budget")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(plt, fig, path)
