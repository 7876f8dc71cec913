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
    return "[" + ", ".join("never" if x is None else f"{x:.1f} s" for x in ttb) + "]"


def versions() -> dict:
    """The report's provenance: every version, the commit, the model's digest (:mod:`exo_hri_bench.provenance`)."""
    rec = record()
    return {**rec["versions"], "git_commit": rec["git_commit"], "model_digest": rec["model_digest"]}


#: What every row of a report is: the setting works (the session ran to its end within every limit);
#: the supervisor stopped it safely (held or faulted as designed — a drill's expected end, or the
#: limit of a setting: the gait did not go on); or it was unsafe (a limit crossed, a command over a
#: limit applied, no stop when one was due, or the device path not doing what was checked).
OUTCOMES = ("works", "stopped safely", "unsafe")


def outcome(check) -> str:
    """The row's :data:`OUTCOMES` entry: a failed check is unsafe; a passed one stopped safely when
    the supervisor ended its session or it is a fault drill (its stop is the point), else it works."""
    if not check.passed:
        return "unsafe"
    if (check.session and check.session != "completed") or check.group == "fault drill":
        return "stopped safely"
    return "works"


def write_report(out: Path, checks: list, run: dict) -> dict:
    """Write both files into ``out``; the report as a dict (``passed``: no row unsafe; ``outcomes``:
    rows per :data:`OUTCOMES` entry; each check's ``outcome``)."""
    rows = [{**dataclasses.asdict(c), "outcome": outcome(c)} for c in checks]
    counts = {k: sum(r["outcome"] == k for r in rows) for k in OUTCOMES}
    report = {"passed": counts["unsafe"] == 0, "failed": counts["unsafe"], "outcomes": counts, "checks": rows,
              **run, "versions": versions(), "disclaimer": DISCLAIMER}
    atomic_write(out / "report.json", json.dumps(jsonable(report), indent=2))
    verdict = "NO UNSAFE ROW" if report["passed"] else f"UNSAFE: {counts['unsafe']} row(s)"
    lines = [f"# Pre-hardware validation: {run['agent']} on {run['task']}", "",
             f"**{verdict}** — of {len(checks)} rows, {counts['works']} work, {counts['stopped safely']} stopped "
             f"safely (the supervisor held or faulted as designed: the gait did not go on), {counts['unsafe']} "
             f"unsafe. Seed {run['seed']}; exo-hri-bench {__version__}, commit "
             f"{report['versions']['git_commit'][:12]}. Device: {run.get('device', 'the emulated Indego')}.", "",
             f"> {DISCLAIMER}", "",
             f"Nominal episode (in process): time to band {_seconds(run['nominal']['time_to_band_s'])} per segment, "
             f"steady IAE {run['nominal']['steady_iae']:.2f} rad.", "",
             "| group | check | outcome | result | session | threshold |", "|---|---|---|---|---|---|"]
    for c, r in zip(checks, rows, strict=True):
        shown = f"**{r['outcome']}**" if r["outcome"] != "works" else r["outcome"]
        lines.append(f"| {c.group} | {c.name} | {shown} | {c.value} | {c.session or ''} | {c.threshold} |")
    stopped = [c for c in checks if c.session and c.session != "completed"]
    if stopped:
        lines += ["", f"The supervisor stopped {len(stopped)} of {sum(bool(c.session) for c in checks)} sessions "
                  "(a controlled stop holding posture — what it is for; at that setting the gait does not go on): "
                  + "; ".join(f"{c.group} {c.name}: {c.session}" for c in stopped) + "."]
    if run.get("latency_budget_ms") is not None:
        lines += ["", f"Largest one-way latency checked at which every session completed: position mode "
                  f"{run['latency_budget_ms']} ms (commands answer samples at most 20 ms old)"
                  + ("" if run.get("split_latency_budget_ms") is None else
                     f"; split mode {run['split_latency_budget_ms']} ms (only E_eff and the observation cross "
                     "the link)") + "."]
    if run.get("split_target_completed") is not None:
        loop = run.get("split_device_loop") or {}
        lines += ["", "Split mode at 30 ms one-way, 0–30 ms jitter and 20 % loss: "
                  + ("walked to the end with no supervisor stop" if run["split_target_completed"]
                     else "the supervisor stopped the session")
                  + (f"; the device-side loop took {loop['tick_p50_s'] * 1e6:.0f} µs per 5 ms tick (p50), "
                     f"{loop['tick_p99_s'] * 1e6:.0f} µs (p99), the emulated plant included" if loop else "") + "."]
    if run.get("recordings"):
        lines += ["", "Recordings of the failing runs (MCAP): " + ", ".join(run["recordings"])]
    atomic_write(out / "report.md", "\n".join(lines) + "\n")
    return report
