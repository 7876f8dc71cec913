"""Figures in the style of the iCPG paper (Figs. 2–4), written as PNG files (Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

_COLORS = {"acpg": "#8c564b", "fixed_gain": "#2ca02c", "td3": "#1f77b4"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_paper_figures(trajectories: dict[str, dict[str, np.ndarray]], env, out_dir: Path) -> list[Path]:
    """``energy.png`` (E and E_eff over time, Figs. 2–3) and ``frequency.png`` (ω vs ω_d, Fig. 4)."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    band = env.scenario.band_rad_s
    paths = []

    fig, ax = plt.subplots(figsize=(8, 3.5))
    for method, tr in trajectories.items():
        ax.plot(tr["t"], tr["energy"], "-.", color=_COLORS.get(method), label=f"E ({method})")
        ax.plot(tr["t"], tr["e_eff"], "-", color=_COLORS.get(method), alpha=0.8, label=f"E_eff ({method})")
    paths.append(_finish(plt, fig, ax, "energy (J)", f"HRI energy and effective energy — {env.scenario.name} user",
                         out_dir / "energy.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    any_tr = next(iter(trajectories.values()))
    t, wd = any_tr["t"], any_tr["omega_d"]
    ax.fill_between(t, wd - band, wd + band, step="pre", color="0.85", label=f"band ±{band} rad/s")
    ax.step(t, wd, "k--", where="pre", lw=1, label="desired ω_d (hidden)")
    for method, tr in trajectories.items():
        ax.plot(tr["t"], tr["omega"], color=_COLORS.get(method), label=f"ω ({method})")
    paths.append(_finish(plt, fig, ax, "gait frequency (rad/s)",
                         f"Gait frequency against the hidden desired frequency — {env.scenario.name} user",
                         out_dir / "frequency.png"))
    return paths


def _finish(plt, fig, ax, ylabel: str, title: str, path: Path) -> Path:
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
