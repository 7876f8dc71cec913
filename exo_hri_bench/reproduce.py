"""Reproduce the iCPG paper's simulation results on the reduced env (paper Sec. IV-A).

Trains TD3 on the scenario's training schedule (5 episodes of 30 s, as in the paper), tunes the
fixed-gain baseline's one gain on the same schedule, then runs ``trials`` test trials of the ACPG
(E_eff = E), the fixed gain and the trained TD3 on the test schedule. All methods meet the same
users: trial ``i`` uses the same env seed for each. All seeds derive from the one ``seed`` through
:class:`numpy.random.SeedSequence`.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench import __version__
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.io import atomic_write
from exo_hri_bench.scenarios import PAPER_SCENARIOS

log = logging.getLogger(__name__)
METHODS = ("acpg", "fixed_gain", "td3")
TRAIN_EPISODES = 5


def trial_seeds(seed: int, trials: int) -> list[int]:
    """Env seeds for the test trials, derived from the run's seed."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(trials)]


def rollout(env: PaperEnv, act, seed: int) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One episode with policy ``act(obs) -> action``; returns its metrics and trajectory."""
    obs, _ = env.reset(seed=seed)
    info: dict[str, Any] = {}
    truncated = terminated = False
    while not (truncated or terminated):
        obs, _, terminated, truncated, info = env.step(act(obs))
    return info["episode_metrics"], env.trajectory()


def _median_or_none(values: list[float | None]) -> float | None:
    """Median over trials where ``None`` (never reached) counts as +inf; None if the median is."""
    x = np.array([np.inf if v is None else v for v in values], float)
    m = float(np.median(x))
    return None if not np.isfinite(m) else m


def summarize(results: dict[str, Any]) -> dict[str, Any]:
    """Per method: median time to band per segment, median steady IAE, median amplification."""
    out: dict[str, Any] = {}
    for method in METHODS:
        r = results[method]
        per_segment = list(zip(*r["time_to_band_s"], strict=True))
        amp = [a for a in r["amplification"] if a is not None]
        out[method] = {
            "median_time_to_band_s": [_median_or_none(list(seg)) for seg in per_segment],
            "reached_fraction": [float(np.mean([v is not None for v in seg])) for seg in per_segment],
            "median_steady_iae": float(np.median(r["steady_iae"])),
            "median_amplification": float(np.median(amp)) if amp else None,
        }
    return out


def reproduce(
    scenario: str,
    out_dir: str | Path,
    trials: int = 30,
    seed: int = 10,
    train_steps: int | None = None,
    progress: bool = True,
    plots: bool = True,
    action_mode: str = "energy",
    train_episodes: int = TRAIN_EPISODES,
) -> dict[str, Any]:
    """Run the reproduction and write ``results.json`` (and plots) into ``out_dir``."""
    from baselines.acpg import ACPGAgent
    from baselines.fixed_gain import FixedGainAgent
    from baselines.td3 import TD3Agent, TD3Config

    if scenario not in PAPER_SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; valid: {list(PAPER_SCENARIOS)}")
    if trials < 1:
        raise ValueError(f"trials must be >= 1 (got {trials})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    probe = PaperEnv(scenario, "test", action_mode=action_mode)
    steps = train_steps if train_steps is not None else train_episodes * probe.max_episode_steps

    log.info("training TD3 on %s for %d steps", scenario, steps)
    td3 = TD3Agent(TD3Config(seed=seed)).train(lambda: PaperEnv(scenario, "train", action_mode=action_mode), steps,
                                               progress=progress)
    fixed = FixedGainAgent().train(lambda: PaperEnv(scenario, "train"), seed=seed)

    seeds = trial_seeds(seed, trials)
    results: dict[str, Any] = {
        "scenario": scenario,
        "seed": seed,
        "package_version": __version__,
        "train_steps": steps,
        "action_mode": action_mode,
        "fixed_gain": None,
        "trials": trials,
        "trial_seeds": seeds,
    }
    examples: dict[str, dict[str, np.ndarray]] = {}
    bar = _progress(total=len(METHODS) * trials, enabled=progress, desc=f"test trials ({scenario})")
    for method in METHODS:
        rec: dict[str, list] = {"time_to_band_s": [], "steady_iae": [], "amplification": []}
        env = PaperEnv(scenario, "test", action_mode=action_mode if method == "td3" else "energy")
        act = {"acpg": ACPGAgent(env).act, "fixed_gain": fixed.act_on(env), "td3": td3.act}[method]
        for i, s in enumerate(seeds):
            m, traj = rollout(env, act, s)
            for key in rec:
                rec[key].append(m[key])
            if i == 0:
                examples[method] = traj
            bar.update(1)
        results[method] = rec
    results["fixed_gain"] = {**results["fixed_gain"], "gain": fixed.gain,
                             "tuning_returns": {f"{g:.4g}": r for g, r in fixed.tuning.items()}}
    bar.close()
    acpg_iae = float(np.median(results["acpg"]["steady_iae"]))
    td3_iae = float(np.median(results["td3"]["steady_iae"]))
    fixed_iae = float(np.median(results["fixed_gain"]["steady_iae"]))
    results["iae_reduction"] = 1.0 - td3_iae / acpg_iae if acpg_iae > 0 else None
    results["iae_reduction_fixed_gain"] = 1.0 - fixed_iae / acpg_iae if acpg_iae > 0 else None
    results["summary"] = summarize(results)
    atomic_write(out / "results.json", json.dumps(results, indent=2))
    if plots:
        from exo_hri_bench.plots import plot_paper_figures

        plot_paper_figures(examples, probe, out)
    return results


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, desc: str):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="trial")


def format_summary(results: dict[str, Any]) -> str:
    """A plain-text table of the summary, one row per method."""
    lines = [f"scenario: {results['scenario']}  trials: {results['trials']}  seed: {results['seed']}"]
    header = f"{'method':<10} {'median time to band per segment (s)':<38} {'reached':<18} {'steady IAE':>10} {'amp':>7}"
    lines.append(header)
    for method in METHODS:
        s = results["summary"][method]
        ttb = ", ".join("never" if v is None else f"{v:.1f}" for v in s["median_time_to_band_s"])
        reached = ", ".join(f"{v:.0%}" for v in s["reached_fraction"])
        amp = "-" if s["median_amplification"] is None else f"{s['median_amplification']:.2f}"
        lines.append(f"{method:<10} {ttb:<38} {reached:<18} {s['median_steady_iae']:>10.3f} {amp:>7}")
    red, red_fixed = results["iae_reduction"], results["iae_reduction_fixed_gain"]
    lines.append(f"iae_reduction (1 - median IAE td3 / acpg): {'-' if red is None else f'{red:.3f}'}")
    lines.append(f"iae_reduction_fixed_gain (gain {results['fixed_gain']['gain']:.3g}): "
                 f"{'-' if red_fixed is None else f'{red_fixed:.3f}'}")
    lines.append(f"td3: {results['train_steps']} training steps, action mode {results['action_mode']}")
    return "\n".join(lines)
