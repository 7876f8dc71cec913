"""``exo-hri-bench bench split``: where split mode stops. The ACPG walks the task's first test episode
in split mode (lockstep, seeded link faults) along three axes — one-way latency, jitter, random
loss — each swept upward until the supervisor stops the session; per axis the largest setting that
completed and the first that did not. Beside them the device-side loop's wall time per 5 ms tick
(p50 / p99, the emulated plant included, this host) and the link's bytes per second each way in both
modes (from the packet sizes)."""

from __future__ import annotations

import numpy as np

from exo_hri_bench.device import wire
from exo_hri_bench.device.faults import LinkFaults

#: The axes, in the order swept: (name, unit, values, the faults of a value).
AXES = (("latency", "ms", (0, 30, 100, 300, 600, 900, 1200), lambda v: LinkFaults(delay_s=v / 1e3)),
        ("jitter", "ms", (30, 100, 300, 1000, 2000), lambda v: LinkFaults(jitter_s=v / 1e3)),
        ("loss", "", (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8), lambda v: LinkFaults(loss=v)))


def bandwidth() -> dict:
    """Bytes per second host → device and device → host in each mode, from the packet sizes (position
    mode streams a COMMAND and a SENSOR per 5 ms period, split mode a COMMAND and an OBSERVE per
    100 ms agent period; the emulator-only WORLD and lockstep's ADVANCE not counted)."""
    s = wire.SIZES
    return {"position": {"up_B_per_s": s[wire.COMMAND] * 200, "down_B_per_s": s[wire.SENSOR] * 200},
            "split": {"up_B_per_s": s[wire.COMMAND] * 10, "down_B_per_s": s[wire.OBSERVE] * 10}}


def sweep(task: str = "weak_muscle", seed: int = 0, progress=None) -> dict:
    """Each axis swept until the first stop (:data:`AXES`); the loop's timing; the bandwidth."""
    from baselines.acpg import ACPGAgent
    from exo_hri_bench.deploy.validate import run_split_trial
    from exo_hri_bench.envs.indego import IndegoEnv

    say = progress or (lambda msg: None)
    like = IndegoEnv(task, split="test")
    policy = ACPGAgent(like)
    like.close()
    axes, ticks = {}, []
    for name, unit, values, faults in AXES:
        rows, tolerated, first_stop = [], None, None
        for v in values:
            say(f"{name} {v:g} {unit}".rstrip())
            run = run_split_trial(policy, task, seed, faults=faults(v))
            held = next((t for t, st in run["monitor"]["states"] if st in ("hold", "fault")), None)
            rows.append({"value": v, "completed": held is None, "held_from_s": held, "fault": run["device"]["fault"],
                         "e_eff_missing_periods": run["device"]["lost_periods"], "periods": run["device"]["period"]})
            ticks += [p / run["ticks_per_period"] for p in run["period_s"]]
            if held is None:
                tolerated = v
            else:
                first_stop = v
                break
        axes[name] = {"unit": unit, "tolerated": tolerated, "first_stop": first_stop, "runs": rows}
    t = np.asarray(ticks)
    return {"task": task, "seed": seed, "axes": axes, "bandwidth": bandwidth(),
            "device_loop_tick_s": {"p50": float(np.median(t)), "p99": float(np.percentile(t, 99)), "n": len(t)}}
