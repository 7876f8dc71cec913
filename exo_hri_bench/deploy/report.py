"""``report.json`` and ``report.md`` of a validation: every check's number, threshold and verdict,
with the versions, seeds and commit that produced them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from exo_hri_bench import __version__
from exo_hri_bench.io import atomic_write, jsonable
from exo_hri_bench.provenance import record

DISCLAIMER = ("An engineering aid before a first session with a person, not a certification: passing shows "
              "that nothing here broke the policy, never that it is safe on a wearer.")


def _seconds(ttb) -> str:
    return "[" + ", ".join("never" if x is None else f"{x:.2f} s" for x in ttb) + "]"


def versions() -> dict:
    """The report's provenance: every version, the commit, the model's digest (:mod:`exo_hri_bench.provenance`)."""
    rec = record()
    return {**rec["versions"], "git_commit": rec["git_commit"], "model_digest": rec["model_digest"]}


def write_report(out: Path, checks: list, run: dict) -> dict:
    """Write both files into ``out``; the report as a dict (``passed``: every check passed)."""
    report = {"passed": all(c.passed for c in checks), "failed": sum(not c.passed for c in checks),
              "checks": [dataclasses.asdict(c) for c in checks], **run, "versions": versions(),
              "disclaimer": DISCLAIMER}
    atomic_write(out / "report.json", json.dumps(jsonable(report), indent=2))
    lines = [f"# Pre-hardware validation: {run['agent']} on {run['task']}", "",
             f"**{'PASSED' if report['passed'] else 'FAILED'}** — {len(checks) - report['failed']} of {len(checks)} "
             f"checks passed. Seed {run['seed']}; exo-hri-bench {__version__}, commit "
             f"{report['versions']['git_commit'][:12]}.", "", f"> {DISCLAIMER}", "",
             f"Nominal episode (in process): time to band {_seconds(run['nominal']['time_to_band_s'])} per segment, "
             f"steady IAE {run['nominal']['steady_iae']:.3f}.", "",
             "| group | check | result | session | threshold | pass |", "|---|---|---|---|---|---|"]
    for c in checks:
        lines.append(f"| {c.group} | {c.name} | {c.value} | {c.session or ''} | {c.threshold} | "
                     f"{'yes' if c.passed else '**no**'} |")
    stopped = [c for c in checks if c.session and c.session != "completed"]
    if stopped:
        lines += ["", f"The supervisor stopped {len(stopped)} of {sum(bool(c.session) for c in checks)} sessions "
                  "(a controlled stop holding posture — what it is for, and a limit of the setting checked): "
                  + "; ".join(f"{c.group} {c.name}: {c.session}" for c in stopped) + "."]
    if run.get("latency_budget_ms") is not None:
        lines += ["", f"Largest one-way latency checked at which every session completed: "
                  f"{run['latency_budget_ms']} ms (commands answer samples at most 20 ms old)."]
    if run.get("recordings"):
        lines += ["", "Recordings of the failing runs (MCAP): " + ", ".join(run["recordings"])]
    atomic_write(out / "report.md", "\n".join(lines) + "\n")
    return report
