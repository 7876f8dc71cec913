"""The reduced env's learning curve: :func:`~exo_hri_bench.reproduce.reproduce` at several training
budgets, each learner's result per budget with a 95 % interval, and the paper's claims checked at each.

Every budget is a whole reproduction (``episodes_<N>/results.json``: the same trial seeds, TD3 and
any ``also`` learners on the same training seeds), so a point of the curve is what ``reproduce
--train-episodes N`` prints. A learner's unit of replication is its training seed: per seed its
``iae_reduction`` (1 − median steady IAE / the ACPG's), its mean score over the test trials and its
median time to band per segment; per budget the median over seeds (mean for the score) with a
percentile-bootstrap 95 % interval that resamples seeds (:mod:`exo_hri_bench.stats`). Five seeds
make wide intervals; they are the honest width of a learner's result at that budget.

The paper's claims (Sec. IV-A), checked per learner and budget on the median over seeds:

- weak: the band reached in under 5 s in every segment where the ACPG never reaches it ("the user
  reached the desired frequencies in less than five seconds");
- strong: ``iae_reduction`` ≥ 0.65 ("the integral of error … was decreased by 65 %").
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench.icpg.metrics import paper_score
from exo_hri_bench.io import atomic_write
from exo_hri_bench.reproduce import CLAIMS, claim_met, iae_reduction
from exo_hri_bench.stats import mean_ci, median_ci, median_reached
from exo_hri_bench.validation import distinct_ints


def parse_budgets(text: str) -> list[int]:
    """``"5,20,100"`` → ``[5, 20, 100]``: distinct numbers of episodes in [1, 10 000], ascending
    (a ValueError naming the text otherwise)."""
    return sorted(distinct_ints(text, 1, 10_000, "training budgets (episodes)"))


def _trial_scores(rec: dict[str, list]) -> list[float]:
    return [paper_score(t, i) for t, i in zip(rec["time_to_band_s"], rec["steady_iae"], strict=True)]


def _segment_medians(rec: dict[str, list]) -> list[float | None]:
    return [median_reached(list(seg)) for seg in zip(*rec["time_to_band_s"], strict=True)]


def learner_point(seed_recs: dict[str, dict[str, list]], acpg_iae: float, seed: int = 0) -> dict[str, Any]:
    """One learner at one budget from its per-seed test trials (``{seed: {"time_to_band_s",
    "steady_iae", …}}``): per seed and over seeds (intervals resample seeds)."""
    per_seed = {s: {"iae_reduction": iae_reduction(rec, acpg_iae), "score": float(np.mean(_trial_scores(rec))),
                    "time_to_band_s": _segment_medians(rec)} for s, rec in seed_recs.items()}
    rows = list(per_seed.values())
    return {
        "seeds": per_seed,
        "iae_reduction": median_ci([r["iae_reduction"] for r in rows if r["iae_reduction"] is not None], seed),
        "score": mean_ci([r["score"] for r in rows], seed),
        "time_to_band_s": [median_ci(list(seg), seed) for seg in zip(*[r["time_to_band_s"] for r in rows],
                                                                     strict=True)],
    }


def reference_point(rec: dict[str, list], acpg_iae: float, seed: int = 0) -> dict[str, Any]:
    """A method that does not learn (the ACPG, the fixed gain): its trials, intervals resample trials."""
    return {"iae_reduction": iae_reduction(rec, acpg_iae), "score": mean_ci(_trial_scores(rec), seed),
            "time_to_band_s": [median_ci(list(seg), seed) for seg in zip(*rec["time_to_band_s"], strict=True)]}


def meets_claim(scenario: str, point: dict[str, Any], acpg: dict[str, Any]) -> bool | None:
    """The paper's claim for ``scenario`` on a learner's point (:func:`~exo_hri_bench.reproduce.claim_met`
    on the medians over seeds)."""
    return claim_met(scenario, point["iae_reduction"]["median"], [seg["median"] for seg in point["time_to_band_s"]],
                     [seg["median"] for seg in acpg["time_to_band_s"]])


def curve_of(scenario: str, runs: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """The curve from reproductions keyed by training episodes (each a ``results.json`` dict)."""
    first = runs[min(runs)]
    acpg_iae = float(np.median(first["acpg"]["steady_iae"]))
    acpg = reference_point(first["acpg"], acpg_iae)
    curve: dict[str, Any] = {
        "scenario": scenario, "claim": CLAIMS.get(scenario), "budgets_episodes": sorted(runs),
        "training_seeds": [int(s) for s in first["td3_seeds"]],
        "trials": first["trials"], "trial_seeds": first["trial_seeds"], "package_version": first["package_version"],
        "action_mode": first["action_mode"], "td3_residual_j": first["td3_residual_j"],
        "acpg": acpg,
        "fixed_gain": {**reference_point(first["fixed_gain"], acpg_iae), "gain": first["fixed_gain"]["gain"]},
        "learners": {},
    }
    for n in sorted(runs):
        r = runs[n]
        recs = {"td3": r["td3_seeds"], **{name: lr["seeds"] for name, lr in r.get("learners", {}).items()}}
        for name, seed_recs in recs.items():
            point = learner_point(seed_recs, acpg_iae)
            point["meets_claim"] = meets_claim(scenario, point, acpg)
            curve["learners"].setdefault(name, {})[str(n)] = point
    return curve


def reproduce_curve(scenario: str, out_dir: str | Path, budgets_episodes: list[int], plots: bool = True,
                    **reproduce_kwargs) -> dict[str, Any]:
    """Run :func:`~exo_hri_bench.reproduce.reproduce` at each budget (episodes of the env) into
    ``out_dir/episodes_<N>``, then write ``curve.json`` (and ``learning_curve.png``) into ``out_dir``."""
    from exo_hri_bench.reproduce import reproduce

    if not budgets_episodes or len(set(budgets_episodes)) != len(budgets_episodes):
        raise ValueError(f"training budgets must be distinct (got {budgets_episodes})")
    out = Path(out_dir)
    runs = {n: reproduce(scenario, out / f"episodes_{n}", train_episodes=n, plots=plots, **reproduce_kwargs)
            for n in sorted(budgets_episodes)}
    curve = curve_of(scenario, runs)
    atomic_write(out / "curve.json", json.dumps(curve, indent=2))
    if plots:
        from exo_hri_bench.plots import plot_learning_curve

        plot_learning_curve(curve, out / "learning_curve.png")
    return curve


def _ci(c: dict[str, Any], fmt: str = "{:.3f}") -> str:
    def one(v):
        return "never" if v is None else fmt.format(v)

    return f"{one(c['median'] if 'median' in c else c['mean'])} [{one(c['ci_low'])}, {one(c['ci_high'])}]"


def format_curve(curve: dict[str, Any]) -> str:
    """The curve as a plain-text table: per learner and budget, per reference method once."""
    lines = [f"learning curve: {curve['scenario']}, {len(curve['training_seeds'])} training seeds x "
             f"{curve['trials']} test trials per budget; median over seeds (score: mean) [95 % CI, resampling seeds]",
             f"{'method':<12} {'episodes':>8}  {'iae_reduction':<24} {'score':<20} median time to band per segment (s)"]

    def row(name: str, episodes: str, p: dict[str, Any]) -> str:
        red = p["iae_reduction"]
        red_s = _ci(red) if isinstance(red, dict) else ("-" if red is None else f"{red:.3f}")
        ttb = ", ".join("never" if s["median"] is None else f"{s['median']:.1f}" for s in p["time_to_band_s"])
        return f"{name:<12} {episodes:>8}  {red_s:<24} {_ci(p['score'], '{:.1f}'):<20} {ttb}"

    lines.append(row("acpg", "-", curve["acpg"]))
    lines.append(row("fixed_gain", "-", curve["fixed_gain"]) + f"  (gain {curve['fixed_gain']['gain']:.3g})")
    for name, points in curve["learners"].items():
        for n, p in points.items():
            verdict = {True: "met", False: "MISSED", None: "n/a"}[p["meets_claim"]]
            lines.append(row(name, n, p) + f"  claim {verdict}")
    if curve["claim"]:
        lines.append(f"the paper's claim ({curve['scenario']}): {curve['claim']}")
    return "\n".join(lines)
