"""Reproduce the iCPG paper's simulation results on the reduced env (paper Sec. IV-A).

Trains TD3 on the scenario's training schedule (5 episodes of 30 s, as in the paper) once per
training seed — ``td3_seeds`` of them, the paper's seed first (10, 11, …) — tunes the fixed-gain
baseline's one gain on the same schedule, then runs ``trials`` test trials of the ACPG (E_eff = E),
the fixed gain and each trained TD3 on the test schedule. All methods and TD3 seeds meet the same
users: trial ``i`` uses the same env seed for each. ``results.json`` keeps every TD3 seed's trials
and summary, and the median over seeds; ``td3`` itself is the paper's seed. Trial seeds
derive from the one ``seed`` through :class:`numpy.random.SeedSequence`.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench import __version__, provenance
from exo_hri_bench.control.runner import run_episode
from exo_hri_bench.envs.paper import PaperEnv
from exo_hri_bench.io import atomic_write
from exo_hri_bench.specs.scenarios import PAPER_SCENARIOS
from exo_hri_bench.stats import median_reached

log = logging.getLogger(__name__)
METHODS = ("acpg", "fixed_gain", "td3")
TRAIN_EPISODES = 5
#: TD3 training seeds by default: one result of a learner is luck (the paper reports one, seed 10).
TD3_SEEDS = 5
#: Learners ``reproduce(also=...)`` can train beside TD3.
OTHER_LEARNERS = ("sac", "ppo", "ddpg")


def trial_seeds(seed: int, trials: int) -> list[int]:
    """Env seeds for the test trials, derived from the run's seed."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(trials)]


def rollout(env: PaperEnv, act, seed: int) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One episode with policy ``act(obs) -> action``; returns its metrics and trajectory."""
    info = run_episode(env, lambda obs, info: act(obs), seed).info
    return info["episode_metrics"], env.trajectory()


def iae_reduction(rec: dict[str, Any], acpg_iae: float) -> float | None:
    """1 − (median steady IAE of a method's trials) / (the ACPG's median): the paper's measure of the
    strong user's result (None when the ACPG's error is 0)."""
    return 1.0 - float(np.median(rec["steady_iae"])) / acpg_iae if acpg_iae > 0 else None


def summarize(results: dict[str, Any], methods: tuple[str, ...] = METHODS) -> dict[str, Any]:
    """Per method: median time to band per segment, median steady IAE, median amplification."""
    out: dict[str, Any] = {}
    for method in methods:
        r = results[method]
        per_segment = list(zip(*r["time_to_band_s"], strict=True))
        amp = [a for a in r["amplification"] if a is not None]
        out[method] = {
            "median_time_to_band_s": [median_reached(list(seg)) for seg in per_segment],
            "reached_fraction": [float(np.mean([v is not None for v in seg])) for seg in per_segment],
            "median_steady_iae": float(np.median(r["steady_iae"])),
            "median_amplification": float(np.median(amp)) if amp else None,
        }
    return out


#: Paper Sec. IV-A: the weak user's bands within this many seconds once TD3 is in the loop.
WEAK_CLAIM_TIME_S = 5.0
#: Paper Sec. IV-A: the strong user's steady-state error reduced by this fraction.
STRONG_CLAIM_IAE_REDUCTION = 0.65
CLAIMS = {"weak": f"median time to band < {WEAK_CLAIM_TIME_S:g} s in every segment the ACPG never reaches",
          "strong": f"median iae_reduction >= {STRONG_CLAIM_IAE_REDUCTION}"}


def claim_met(scenario: str, reduction: float | None, time_to_band_s: list, acpg_time_to_band_s: list
              ) -> bool | None:
    """Whether a learner's medians meet the paper's claim for ``scenario`` (Sec. IV-A): weak, a time to
    band under :data:`WEAK_CLAIM_TIME_S` in every segment the ACPG never reaches (``None`` for never);
    strong, ``iae_reduction`` >= :data:`STRONG_CLAIM_IAE_REDUCTION`. ``None``: the scenario makes no
    claim, or the ACPG reaches every band so the weak claim names no segment."""
    if scenario == "strong":
        return reduction is not None and reduction >= STRONG_CLAIM_IAE_REDUCTION
    if scenario == "weak":
        segments = [i for i, t in enumerate(acpg_time_to_band_s) if t is None]
        if not segments:
            return None
        return all(time_to_band_s[i] is not None and time_to_band_s[i] < WEAK_CLAIM_TIME_S for i in segments)
    return None


def _median_over_seeds(per_seed: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The median over TD3 seeds of each seed's medians (a segment never reached counts as +inf),
    with the seeds' range of steady IAE and iae_reduction."""
    rows = list(per_seed.values())
    ttb = [median_reached(list(seg)) for seg in zip(*[r["median_time_to_band_s"] for r in rows], strict=True)]
    iae = [r["median_steady_iae"] for r in rows]
    red = [r["iae_reduction"] for r in rows if r["iae_reduction"] is not None]
    return {"seeds": [int(s) for s in per_seed], "median_time_to_band_s": ttb,
            "median_steady_iae": float(np.median(iae)), "steady_iae_range": [float(min(iae)), float(max(iae))],
            "median_iae_reduction": float(np.median(red)) if red else None,
            "iae_reduction_range": [float(min(red)), float(max(red))] if red else None}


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
    td3_seeds: int = TD3_SEEDS,
    residual_j: float | None = None,
    also: tuple[str, ...] = (),
    seed_list: list[int] | None = None,
) -> dict[str, Any]:
    """Run the reproduction and write ``results.json`` (and plots) into ``out_dir``. TD3 acts as the
    paper's does, E_eff itself (``residual_j=None``), or as the leaderboard's learners do, a
    correction of ``residual_j`` joules at most around the ACPG (:mod:`baselines.sb3_agents`).
    ``also`` names further learners (:data:`OTHER_LEARNERS`, SB3's defaults as registered) trained
    beside TD3 on the same seeds and budget and acting as TD3 does (E_eff itself, or the same
    residual); ``results["learners"]`` keeps each seed's summary and the median over seeds."""
    from baselines.acpg import ACPGAgent
    from baselines.fixed_gain import FixedGainAgent
    from baselines.td3 import TD3Agent, TD3Config

    if scenario not in PAPER_SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; valid: {list(PAPER_SCENARIOS)}")
    if trials < 1 or td3_seeds < 1:
        raise ValueError(f"trials and td3_seeds must be >= 1 (got {trials}, {td3_seeds})")
    training_seeds = list(seed_list) if seed_list else list(range(seed, seed + td3_seeds))
    unknown = [a for a in also if a not in OTHER_LEARNERS]
    if unknown or len(set(also)) != len(also):
        raise ValueError(f"also: learners among {OTHER_LEARNERS}, each once (got {list(also)})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    probe = PaperEnv(scenario, "test", action_mode=action_mode)
    steps = train_steps if train_steps is not None else train_episodes * probe.max_episode_steps

    def train_env():
        return PaperEnv(scenario, "train", action_mode=action_mode)

    td3_runs = {}
    for s in training_seeds:
        log.info("training TD3 (seed %d) on %s for %d steps", s, scenario, steps)
        td3_runs[s] = TD3Agent(TD3Config(seed=s, residual_j=residual_j)).train(train_env, steps, progress=progress)
    fixed = FixedGainAgent().train(lambda: PaperEnv(scenario, "train"), seed=seed)
    from baselines.registry import make_agent

    others = {}  # (name, seed) -> agent
    for name in also:
        for s in training_seeds:
            log.info("training %s (seed %d) on %s for %d steps", name, s, scenario, steps)
            others[(name, s)] = make_agent(name, residual_j=residual_j).train(train_env, steps, s, progress=progress)

    seeds = trial_seeds(seed, trials)
    results: dict[str, Any] = {
        "scenario": scenario,
        "seed": seed,
        "package_version": __version__,
        "provenance": provenance.record(),
        "train_steps": steps,
        "action_mode": action_mode,
        "td3_residual_j": residual_j,
        "fixed_gain": None,
        "trials": trials,
        "trial_seeds": seeds,
    }
    examples: dict[str, dict[str, np.ndarray]] = {}
    runs = [("acpg", None), ("fixed_gain", None), *[("td3", s) for s in td3_runs], *others]
    bar = _progress(total=len(runs) * trials, enabled=progress, desc=f"test trials ({scenario})")
    for method, td3_seed in runs:
        rec: dict[str, list] = {"time_to_band_s": [], "steady_iae": [], "amplification": []}
        env = PaperEnv(scenario, "test", action_mode="energy" if method in ("acpg", "fixed_gain") else action_mode)
        if method == "acpg":
            act = ACPGAgent(env).act
        elif method in also:
            act = others[(method, td3_seed)].act
        else:
            act = fixed.act_on(env) if method == "fixed_gain" else td3_runs[td3_seed].act
        for i, s in enumerate(seeds):
            m, traj = rollout(env, act, s)
            for key in rec:
                rec[key].append(m[key])
            if i == 0 and td3_seed in (None, training_seeds[0]):
                examples[method] = traj
            bar.update(1)
        if method in also:
            results.setdefault("learners", {}).setdefault(method, {"seeds": {}})["seeds"][str(td3_seed)] = rec
        elif method != "td3":
            results[method] = rec
        else:
            results.setdefault("td3_seeds", {})[str(td3_seed)] = rec
            if td3_seed == training_seeds[0]:  # the paper's seed by default
                results["td3"] = rec
    results["fixed_gain"] = {**results["fixed_gain"], "gain": fixed.gain,
                             "tuning_returns": {f"{g:.4g}": r for g, r in fixed.tuning.items()}}
    bar.close()
    acpg_iae = float(np.median(results["acpg"]["steady_iae"]))

    results["iae_reduction"] = iae_reduction(results["td3"], acpg_iae)
    results["iae_reduction_fixed_gain"] = iae_reduction(results["fixed_gain"], acpg_iae)
    results["summary"] = summarize(results)

    def per_seed(name: str, recs: dict) -> dict:
        return {s: {**summarize({name: rec}, (name,))[name], "iae_reduction": iae_reduction(rec, acpg_iae)}
                for s, rec in recs.items()}

    results["td3_seeds_summary"] = per_seed("td3", results["td3_seeds"])
    results["td3_median_over_seeds"] = _median_over_seeds(results["td3_seeds_summary"])
    for name, learner in results.get("learners", {}).items():
        per_seed_summary = per_seed(name, learner["seeds"])
        results["learners"][name] = {"seeds": learner["seeds"], "seeds_summary": per_seed_summary,
                                     "median_over_seeds": _median_over_seeds(per_seed_summary)}
    atomic_write(out / "results.json", json.dumps(results, indent=2))
    if plots:
        from exo_hri_bench.plots import plot_paper_figures

        plot_paper_figures(examples, probe, out, caption=f"test trial seed {seeds[0]}, TD3 training seed {seed}")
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


def _times(values) -> str:
    """Time to band per segment as the summary prints it."""
    return ", ".join("never" if v is None else f"{v:.1f}" for v in values)


def format_summary(results: dict[str, Any]) -> str:
    """The result first (TD3's median over its training seeds and whether the paper's claim is met),
    then a table per method, each seed, and what the columns mean."""
    m = results["td3_median_over_seeds"]
    verdict = claim_met(results["scenario"], m["median_iae_reduction"], m["median_time_to_band_s"],
                        results["summary"]["acpg"]["median_time_to_band_s"])
    red = "-" if m["median_iae_reduction"] is None else (
        f"{m['median_iae_reduction']:.3f} (seeds range {m['iae_reduction_range'][0]:.3f} to "
        f"{m['iae_reduction_range'][1]:.3f})")
    lines = [f"RESULT ({results['scenario']} user, {results['trials']} test trials): TD3 median over "
             f"{len(m['seeds'])} training seeds: iae_reduction {red}; time to band per segment (s) "
             f"{_times(m['median_time_to_band_s'])}",
             f"the paper's claim ({CLAIMS[results['scenario']]}): "
             + {True: "MET", False: "MISSED", None: "not applicable"}[verdict], "",
             f"scenario: {results['scenario']}  trials: {results['trials']}  seed: {results['seed']}"]
    header = f"{'method':<10} {'median time to band per segment (s)':<38} {'reached':<18} {'steady IAE':>10} {'amp':>7}"
    lines.append(header)
    for method in METHODS:
        s = results["summary"][method]
        ttb = _times(s["median_time_to_band_s"])
        reached = ", ".join(f"{v:.0%}" for v in s["reached_fraction"])
        amp = "-" if s["median_amplification"] is None else f"{s['median_amplification']:.2f}"
        lines.append(f"{method:<10} {ttb:<38} {reached:<18} {s['median_steady_iae']:>10.3f} {amp:>7}")
    red, red_fixed = results["iae_reduction"], results["iae_reduction_fixed_gain"]
    lines.append(f"iae_reduction (1 - median IAE td3 / acpg): {'-' if red is None else f'{red:.3f}'}")
    lines.append(f"iae_reduction_fixed_gain (gain {results['fixed_gain']['gain']:.3g}): "
                 f"{'-' if red_fixed is None else f'{red_fixed:.3f}'}")
    rj = results.get("td3_residual_j")
    how = "E_eff as the action (the paper)" if rj is None else f"a correction of at most {rj:g} J around the ACPG"
    lines.append(f"td3: {results['train_steps']} training steps, env action mode {results['action_mode']}, {how}; "
                 f"the table's td3 row is training seed {results['seed']}")
    for s, r in results["td3_seeds_summary"].items():
        ttb = _times(r["median_time_to_band_s"])
        red = "-" if r["iae_reduction"] is None else f"{r['iae_reduction']:.3f}"
        lines.append(f"  td3 seed {s:>4}: time to band {ttb}; steady IAE {r['median_steady_iae']:.3f}; "
                     f"iae_reduction {red}")
    ttb = _times(m["median_time_to_band_s"])
    red = "-" if m["median_iae_reduction"] is None else (f"{m['median_iae_reduction']:.3f} (range "
                                                         f"{m['iae_reduction_range'][0]:.3f} to "
                                                         f"{m['iae_reduction_range'][1]:.3f})")
    lines.append(f"  td3 median over {len(m['seeds'])} seeds: time to band {ttb}; steady IAE "
                 f"{m['median_steady_iae']:.3f}; iae_reduction {red}")
    for name, learner in results.get("learners", {}).items():
        m = learner["median_over_seeds"]
        ttb = _times(m["median_time_to_band_s"])
        red = "-" if m["median_iae_reduction"] is None else f"{m['median_iae_reduction']:.3f}"
        lines.append(f"{name} (acting as td3) median over {len(m['seeds'])} seeds: time to band {ttb}; "
                     f"steady IAE {m['median_steady_iae']:.3f}; iae_reduction {red}")
    lines += ["", "columns: reached = share of trials whose band was reached and held, per segment; steady IAE = "
              "integral of |omega - omega_d| after settling (rad), median over trials; amp = median E_eff / E "
              "(the amplification the policy applies to the user's energy; 1 for the ACPG); iae_reduction = "
              "1 - median steady IAE / the ACPG's"]
    return "\n".join(lines)
