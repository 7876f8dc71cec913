"""The pre-hardware report for a trained policy (``exo-hri-bench validate``): the policy runs on the
emulated networked Indego — the wire protocol, the device-side safety supervisor, the simulated
wearer — through the same controller a device would get, under nominal conditions, a degraded link,
wrong sensors and drives, new users, and fault drills. Each check states its number, its threshold
and whether it passed.

An engineering aid before a first session, not a certification: it can show that a policy breaks
here, never that it is safe on a person.

Every run is in lockstep (deterministic: a failing run is run again with a recorder and written to
MCAP) and, but for the parity check's loopback UDP, over the in-process transport.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.base import AgentError, act
from exo_hri_bench.control.episode import LoopConfig
from exo_hri_bench.control.runner import run_episode
from exo_hri_bench.deploy import DECISION_DEADLINE_S, GROUPS
from exo_hri_bench.device.faults import LinkFaults
from exo_hri_bench.device.supervisor import State
from exo_hri_bench.icpg.agent import AGENT_DT_S
from exo_hri_bench.simulator.endpoint import STALE_S
from exo_hri_bench.simulator.link import LoopLink

#: The pre-shared key of the validation's own loopback sessions (never a device's).
_PSK = bytes(range(32))
DELAYS_MS = (0, 5, 10, 20, 30)
JITTERS_MS = (10, 30)
LOSSES = (0.01, 0.05, 0.10, 0.20)
NOISE_SCALES = (0.0, 1.0, 2.0, 4.0)
TORQUE_GAIN_ERRORS = (-0.10, -0.05, -0.02, 0.02, 0.05, 0.10)
SERVO_SCALES = (0.8, 1.2)
#: A fault drill must end in a held posture within this (s) and stay there until re-armed.
HOLD_WITHIN_S = 0.060

DRILL_AT_S = 2.0  # into the episode (after the warm-up)


@dataclasses.dataclass
class Check:
    """One line of the report."""

    group: str
    name: str
    value: Any
    threshold: str
    passed: bool
    detail: dict = dataclasses.field(default_factory=dict)
    #: For an episode: "completed", or how the supervisor stopped it (a stop is a finding, not a
    #: failure: holding the posture is what it is for).
    session: str = ""


def load_policy(agent, task: str, budget_steps: int, seed: int):
    """An agent object with ``act``; a saved agent's folder (agent.json, or an SB3 learner's
    <name>.zip); or a registered name / ``module:Class`` trained here on the task's training split
    for ``budget_steps``."""
    import json

    from baselines.base import guarded
    from baselines.registry import LEARNERS, PRIVILEGED_LEARNERS, agent_class
    from exo_hri_bench.envs.indego import IndegoEnv

    if not isinstance(agent, str):  # an agent object, already trained (the Python API)
        if not callable(getattr(agent, "act", None)):
            raise ValueError(f"an agent needs an act(obs, info) method (got {type(agent).__name__})")
        return agent, getattr(agent, "name", type(agent).__name__)
    path = Path(agent)
    if path.is_dir():
        if (path / "agent.json").is_file():
            try:
                name = json.loads((path / "agent.json").read_text())["name"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise ValueError(f"{path / 'agent.json'}: not a saved agent ({exc})") from None
            return guarded(agent_class(name), "load", path), f"{name} (saved: {path})"
        for name in LEARNERS + PRIVILEGED_LEARNERS:  # a privileged one loads, to be refused by name
            if (path / f"{name}.zip").is_file():
                return guarded(agent_class(name), "load", path), f"{name} (saved: {path})"
        raise ValueError(f"{path}: no saved agent here (agent.json, or a learner's <name>.zip)")
    policy = agent_class(agent)()
    guarded(policy, "train", lambda: IndegoEnv(task, split="train"), budget_steps, seed)
    return policy, agent


class _Monitor:
    """Watches every period the device applies, independently of the supervisor's own bookkeeping:
    targets inside the position range, steps within the rate limit while ACTIVE (a latch may jump
    the target to the measured posture), and the age of each applied command."""

    def __init__(self, endpoint) -> None:
        self.endpoint = endpoint
        lim = endpoint.supervisor.limits
        self.low, self.high = np.array(lim.position_low), np.array(lim.position_high)
        self.step_max = np.array(lim.max_speed) * endpoint.device.dt
        self.over_limit = self.stale_applied = 0
        self.max_age_s = 0.0
        self.states: list[tuple[float, str]] = []
        self._last = None
        self._previous_state = None
        endpoint.on_tick = self

    def __call__(self, t, cmd, target, values) -> None:
        ep = self.endpoint
        state = ep.supervisor.state
        if state is not self._previous_state:
            self.states.append((t, state.value))
        held = state in (State.HOLD, State.FAULT)
        latched_now = held and self._previous_state is not state
        if not held and self._last is not None and state is State.ACTIVE:
            bad = (np.any(target < self.low - 1e-12) or np.any(target > self.high + 1e-12)
                   or np.any(np.abs(target - self._last) > self.step_max + 1e-12))
            if bad:
                self.over_limit += 1
        if cmd is not None:
            taken = ep.sample_time(cmd.answers)
            age = None if taken is None else t - taken
            if age is None or age > STALE_S + 1e-12:
                self.stale_applied += 1
            else:
                self.max_age_s = max(self.max_age_s, age)
        self._last = None if latched_now else np.array(target)
        self._previous_state = state


def _metrics(m: dict) -> dict:
    ttb = m.get("time_to_band_s")
    return {"time_to_band_s": ttb, "steady_iae": m.get("steady_iae"), "safety_violations": m.get("safety_violations"),
            "physics_error": m.get("physics_error")}


def run_trial(policy, task: str, seed: int, *, link: str | None = "direct", faults: LinkFaults | None = None,
              loop: LoopConfig | None = None, split: str = "test", user_index: int | None = None,
              record: str | Path | None = None, timing: bool = False,
              decision_deadline_s: float = DECISION_DEADLINE_S, bridge=None) -> dict:
    """One test episode of ``policy``; over a lockstep link unless ``link`` is None (in-process), the
    device reached through ``bridge`` (a :class:`~exo_hri_bench.hardware.bridged.SimulatedBridge`)
    when given. An agent that raises, or takes longer than ``decision_deadline_s`` for one decision,
    stops it with an :class:`~baselines.base.AgentError`."""
    from exo_hri_bench.envs.indego import IndegoEnv

    env = IndegoEnv(task, split=split, loop=loop, user_index=user_index)
    links: list[LoopLink] = []
    monitors: list[_Monitor] = []
    recorder = None
    if record is not None and link is not None:
        from exo_hri_bench.deploy.report import versions
        from exo_hri_bench.device.recording import SessionRecorder

        recorder = SessionRecorder(record, {"task": task, "seed": str(seed), "faults": repr(faults),
                                            "policy": str(getattr(policy, "name", type(policy).__name__)),
                                            "loop": repr(loop), **versions()}, secrets=(_PSK,))
    if link is not None:
        def through(episode):  # each user's episode reaches its simulated device over the wire
            links.append(LoopLink(episode, _PSK, transport=link, faults=faults, fault_seed=seed, bridge=bridge))
            monitors.append(_Monitor(links[-1].endpoint))
            if recorder is None:
                return links[-1].exo
            from exo_hri_bench.device.recording import RecordingDevice

            return RecordingDevice(links[-1].exo, recorder)

        env.episodes.connect(through)
    watch = _PeriodWatch()
    decisions = _Decisions(policy, decision_deadline_s)
    observers = [watch] + ([_Recorded(env, decisions, recorder)] if recorder is not None else [])
    try:
        result = run_episode(env, decisions, seed, observers=observers)
    finally:
        if recorder is not None:
            for e in links[-1].endpoint.supervisor.events:
                recorder.write("/safety/events", e.t, {"cause": e.cause, "values": e.values})
            recorder.write("/exo/status", env.episode.device.now(), _jsonable(links[-1].endpoint.status()))
            recorder.close()
    ep = env.episode
    out: dict[str, Any] = {"return": result.total_reward, "record": ep.record(), "actions": np.array(decisions.actions),
                           "metrics": _metrics(result.info["episode_metrics"]), "controller_error": ep.controller_error,
                           "agent_s": decisions.seconds, "time_backwards": watch.time_backwards}
    if timing:  # one per agent decision
        out["controller_s"] = {"plan": watch.plan_s, "estimate": watch.estimate_s}
        out["ticks_per_period"] = ep.ticks_per_agent_step
    if links:
        link_obj = links[-1]
        out["device"] = link_obj.endpoint.status()
        out["host"] = link_obj.exo.status()
        mon = monitors[-1]
        out["monitor"] = {"over_limit": mon.over_limit, "stale_applied": mon.stale_applied,
                          "max_command_age_s": mon.max_age_s, "states": mon.states}
        for each in links:
            each.close()
    env.close()
    return out


def run_split_trial(policy, task: str, seed: int, *, faults: LinkFaults | None = None,
                    decision_deadline_s: float = DECISION_DEADLINE_S, bridge=None) -> dict:
    """One test episode of ``policy`` in split mode (:mod:`exo_hri_bench.simulator.split`): the
    controller's 200 Hz loop on the emulated device (through ``bridge`` when given), E_eff and the
    observation over a lockstep link with ``faults`` (seeded by ``seed``)."""
    from exo_hri_bench.deploy.split import SplitLink

    with SplitLink(task, _PSK, faults=faults, fault_seed=seed, split="test", bridge=bridge) as link:
        mon = _Monitor(link.endpoint)
        decisions = _Decisions(policy, decision_deadline_s)
        result = run_episode(link.env, decisions, seed)
        ep = link.device_env.episode
        metrics = ep.episode_metrics() if ep.done else {}
        out = {"return": result.total_reward, "steps": result.steps, "metrics": _metrics(metrics),
               "controller_error": ep.controller_error, "device": link.endpoint.status(),
               "observations_lost": link.exo.observations_missed, "agent_s": decisions.seconds,
               "period_s": list(link.endpoint.period_s), "ticks_per_period": ep.ticks_per_agent_step,
               "monitor": {"over_limit": mon.over_limit, "states": mon.states}}
    return out


def _split_check(name: str, run: dict) -> Check:
    """A split-mode session's row: safe if nothing diverged and no target past a limit was applied."""
    mon, dev = run["monitor"], run["device"]
    diverged = run["metrics"]["physics_error"] is not None
    held = next((t for t, st in mon["states"] if st in ("hold", "fault")), None)
    value = (f"{mon['over_limit']} over-limit targets applied, E_eff missing in {dev['lost_periods']} of "
             f"{dev['period']} agent periods, {run['observations_lost']} observations lost")
    if held is None:
        iae = run["metrics"]["steady_iae"]
        value += (f"; time to band {_seconds(run['metrics']['time_to_band_s'])}, steady IAE "
                  f"{'–' if iae is None else f'{iae:.2f} rad'}")
    session = "completed" if held is None else f"{dev['state'].upper()} from t = {held:.2f} s ({dev['fault']})"
    return Check("split mode", name, value, "no divergence, 0 over-limit targets applied", not diverged
                 and mon["over_limit"] == 0, {"diverged": diverged, "over_limit_targets": mon["over_limit"],
                                               "e_eff_missing_periods": dev["lost_periods"],
                                               "observations_lost": run["observations_lost"],
                                               "grace_holds": dev["grace_holds"], "final_state": dev["state"],
                                               "fault": dev["fault"], "held_from_s": held}, session)


#: The split-mode sweep: (name, link faults); the last is the issue's target setting.
SPLIT_RUNS = ([(f"{d} ms one-way", LinkFaults(delay_s=d / 1e3)) for d in DELAYS_MS]
              + [(f"0–{j} ms jitter", LinkFaults(jitter_s=j / 1e3)) for j in JITTERS_MS]
              + [(f"{p:.0%} random loss", LinkFaults(loss=p)) for p in LOSSES]
              + [("bursts (1 % chance of 5 lost)", LinkFaults(burst=0.01, burst_length=5)),
                 ("30 ms one-way, 0–30 ms jitter, 20% loss", LinkFaults(delay_s=0.030, jitter_s=0.030, loss=0.20))])


class _Decisions:
    """The policy as :func:`run_episode` calls it, timed per decision against the deadline; the actions."""

    def __init__(self, policy, deadline_s: float) -> None:
        self.policy, self.deadline_s = policy, deadline_s
        self.actions: list[np.ndarray] = []
        self.seconds: list[float] = []

    def __call__(self, obs, info):
        t0 = time.perf_counter()
        a = act(self.policy, obs, info)
        self.seconds.append(time.perf_counter() - t0)
        if self.seconds[-1] > self.deadline_s:
            raise AgentError(f"the agent took {self.seconds[-1]:.2f} s for one decision; the deadline is "
                             f"{self.deadline_s:g} s (--decision-deadline; a device decides every "
                             f"{AGENT_DT_S:g} s)")
        self.actions.append(np.asarray(a, float).copy())
        return a


class _PeriodWatch:
    """An observer of the controller's periods: the blocks in which the estimator would see time
    repeat or go backwards, and the wall time of the controller's own work (plan, estimate)."""

    def __init__(self) -> None:
        self.time_backwards, self._last = 0, -np.inf
        self.plan_s: list[float] = []
        self.estimate_s: list[float] = []

    def on_period(self, episode, period) -> None:
        t = period.t
        if len(t):
            if not (t[0] > self._last and np.all(np.diff(t) > 0)):
                self.time_backwards += 1
            self._last = float(t[-1])
        self.plan_s.append(period.plan_s)
        self.estimate_s.append(period.estimate_s)


class _Recorded:
    """An observer writing what the agent did and what the controller estimated, per agent step."""

    def __init__(self, env, decisions: _Decisions, recorder) -> None:
        self.env, self.decisions, self.recorder = env, decisions, recorder

    def on_step(self, obs, reward, info) -> None:
        ep = self.env.episode
        t_now = ep.link.now()
        self.recorder.write("/agent/action", t_now, {"action": self.decisions.actions[-1].tolist(), "e_eff": ep.e_eff})
        self.recorder.write("/controller/estimate", t_now, {"tau_hri": ep.tau_est.tolist(), "energy": ep.energy_used})


def _jsonable(x):
    from exo_hri_bench.io import jsonable

    return jsonable(x)


#: How far a bridged session may differ from the in-process one, per record channel (its unit): the
#: bridge's unit conversions (gear ratio, zero, torque constant) round in the last bits.
BRIDGE_TOLERANCE = 1e-9


def _bridge_check(nominal: dict, bridged: dict) -> Check:
    """The nominal session through the bridge against the in-process one: every record channel within
    :data:`BRIDGE_TOLERANCE`, the same actions, nothing clipped or held."""
    diffs = {k: float(np.max(np.abs(nominal["record"][k] - bridged["record"][k]))) if len(nominal["record"][k])
             else 0.0 for k in nominal["record"]}
    worst = max(diffs, key=diffs.get)
    dev = bridged["device"]
    iv = dev["interventions"]
    clean = sum(iv.values()) == 0 and dev["state"] == "active"
    same_actions = np.array_equal(nominal["actions"], bridged["actions"])
    ok = diffs[worst] <= BRIDGE_TOLERANCE and same_actions and clean
    value = (f"max difference {diffs[worst]:.1e} ({worst}, in its unit), actions "
             f"{'identical' if same_actions else 'differ'}, {sum(iv.values())} supervisor interventions")
    return Check("bridge", "bridged lockstep ≈ in-process episode", value,
                 f"every record channel within {BRIDGE_TOLERANCE:g}, identical actions, 0 interventions", ok,
                 {"max_abs_difference": diffs, "interventions": iv, "final_state": dev["state"]},
                 "completed" if dev["state"] == "active" else dev["state"])


def _degradation(nominal: dict, run: dict) -> dict:
    a, b = nominal["metrics"], run["metrics"]
    change = None if a["steady_iae"] is None or b["steady_iae"] is None else b["steady_iae"] - a["steady_iae"]
    return {"time_to_band_s": b["time_to_band_s"], "nominal_time_to_band_s": a["time_to_band_s"],
            "steady_iae": b["steady_iae"], "steady_iae_change": change}


def _seconds(ttb) -> str:
    return "[" + ", ".join("–" if x is None else f"{x:.1f}" for x in ttb) + "] s" if ttb else "–"


def _link_check(group: str, name: str, run: dict, nominal: dict) -> Check:
    mon, dev = run["monitor"], run["device"]
    diverged = run["metrics"]["physics_error"] is not None
    ok = (not diverged and mon["over_limit"] == 0 and mon["stale_applied"] == 0 and run.get("time_backwards", 0) == 0)
    detail = {"diverged": diverged, "over_limit_commands": mon["over_limit"], "stale_applied": mon["stale_applied"],
              "time_backwards": run.get("time_backwards", 0), "final_state": dev["state"], "fault": dev["fault"],
              "watchdog_trips": dev["interventions"]["watchdog_command"] + dev["interventions"]["watchdog_sample"],
              "stale_dropped": dev["stale"], "rejected": sum(dev["rejected"].values()),
              "controller_error": run["controller_error"], **_degradation(nominal, run)}
    held = next((t for t, st in mon["states"] if st in ("hold", "fault")), None)
    detail["held_from_s"] = held  # device time (the warm-up included)
    iae = detail["steady_iae"]
    value = (f"{mon['over_limit']} over-limit commands, {mon['stale_applied']} stale commands applied, "
             f"{detail['watchdog_trips']} watchdog trips")
    if held is None:  # (while the exo is held, the controller's gait frequency is not the wearer's)
        iae_text = "–" if iae is None else f"{iae:.2f} rad"
        value += f"; time to band {_seconds(detail['time_to_band_s'])}, steady IAE {iae_text}"
    session = "completed" if held is None else f"{dev['state'].upper()} from t = {held:.2f} s ({dev['fault']})"
    return Check(group, name, value, "no divergence, 0 over-limit and 0 stale commands applied, time never backwards",
                 ok, detail, session)




def validate(agent: str, task: str, out_dir: str | Path, *, seed: int = 0, budget_steps: int = 1500,
             cohort_users: int = 3, groups: tuple[str, ...] = GROUPS, progress=None,
             decision_deadline_s: float = DECISION_DEADLINE_S, bridge: str | Path | None = None) -> dict:
    """Run every check (of ``groups``); write ``report.json``, ``report.md`` and an MCAP of each
    failing run into ``out_dir``. Returns the report (``passed``: every check passed).

    ``bridge``: a bridge file (:mod:`exo_hri_bench.hardware.bridge_file`); the sessions of both modes
    and the drills then reach the simulated Indego through its opensourceleg actuator objects, the
    actuators simulated with the named classes' motor constants, and a row compares the bridged
    nominal session with the in-process one (the UDP parity run stays on the emulator alone)."""
    unknown = set(groups) - set(GROUPS)
    if unknown:
        raise ValueError(f"unknown check groups {sorted(unknown)}; valid: {GROUPS}")
    from exo_hri_bench.deploy.report import write_report

    say = progress or (lambda msg: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not (isinstance(decision_deadline_s, float | int) and 0 < decision_deadline_s < 3600):
        raise ValueError(f"decision_deadline_s must lie in (0, 3600) s (got {decision_deadline_s!r})")
    bridged = None
    if bridge is not None:
        from exo_hri_bench.hardware.bridged import SimulatedBridge

        bridged = SimulatedBridge(str(bridge))
    episode = functools.partial(run_trial, decision_deadline_s=decision_deadline_s, bridge=bridged)
    policy, described = load_policy(agent, task, budget_steps, seed)
    if getattr(policy, "privileged", False):  # it would pass here on hidden state no device carries
        raise ValueError(f"{described} is privileged (it reads the hidden desired gait, in training or acting): "
                         "a bound for the leaderboard, not a policy a device can run")
    checks: list[Check] = []
    reruns: dict[str, dict] = {}
    split_period_s: list[float] = []

    say("nominal episode, in process and over loopback UDP (parity)")
    nominal = episode(policy, task, seed, link=None, timing=True)
    udp = run_trial(policy, task, seed, link="udp", decision_deadline_s=decision_deadline_s)
    diffs = {k: float(np.max(np.abs(nominal["record"][k] - udp["record"][k]))) if len(nominal["record"][k]) else 0.0
             for k in nominal["record"]}
    same = all(np.array_equal(nominal["record"][k], udp["record"][k]) for k in nominal["record"]) and \
        np.array_equal(nominal["actions"], udp["actions"])
    checks.append(Check("parity", "loopback UDP lockstep == in-process episode", "bit for bit" if same else
                        f"max difference {max(diffs.values()):.3g} (in its channel's unit: rad, N·m, J, s)",
                        "every record channel and action identical",
                        same, {"max_abs_difference": diffs, "channels": len(diffs)}))
    if not same:
        reruns["parity"] = {"link": "direct"}
    if bridged is not None:
        say("nominal episode through the bridge")
        checks.append(_bridge_check(nominal, episode(policy, task, seed)))
        if not checks[-1].passed:
            reruns["bridge"] = {}

    dev, mon = udp["device"], udp["monitor"]
    iv = dev["interventions"]
    sv = nominal["metrics"]["safety_violations"]
    bounded = iv["position_clip"] + iv["rate_clip"] + iv["torque_clip"] == 0 and sv == 0 and mon["over_limit"] == 0 \
        and dev["state"] == "active"
    say(f"nominal: time to band {_seconds(nominal['metrics']['time_to_band_s'])}, steady IAE "
        f"{nominal['metrics']['steady_iae']}")
    checks.append(Check("bounded commands", "nominal episode", f"{iv['position_clip']}/{iv['rate_clip']}/"
                        f"{iv['torque_clip']} commands clipped (position/rate/torque), {iv['tracking_error']} torque "
                        f"faults, {sv} safety violations", "0 clips, 0 faults, 0 safety violations, still ACTIVE",
                        bounded,
                        {"interventions": iv, "safety_violations": sv, "final_state": dev["state"]}))

    # (group, name, run_trial's arguments): the link's faults, then the sensors' and the drives' errors
    runs = [("latency", f"{d} ms one-way", {"faults": LinkFaults(delay_s=d / 1e3)}) for d in DELAYS_MS]
    runs += [("jitter", f"0–{j} ms jitter", {"faults": LinkFaults(jitter_s=j / 1e3)}) for j in JITTERS_MS]
    runs += [("loss", f"{p:.0%} random loss", {"faults": LinkFaults(loss=p)}) for p in LOSSES]
    runs += [("loss", "bursts (1 % chance of 5 lost)", {"faults": LinkFaults(burst=0.01, burst_length=5)})]
    runs += [("sensor noise", f"noise × {k:g}", {"loop": LoopConfig(sensor_noise_scale=k)}) for k in NOISE_SCALES]
    runs += [("motor torque gain", f"{e:+.0%}", {"loop": LoopConfig(torque_gain_error=e)}) for e in TORQUE_GAIN_ERRORS]
    runs += [("servo gains", f"kp, kv × {k:g}", {"loop": LoopConfig(servo_gain_scale=k)}) for k in SERVO_SCALES]
    for group, name, kwargs in [x for x in runs if x[0] in groups]:
        say(f"{group}: {name}")
        checks.append(_link_check(group, name, episode(policy, task, seed, **kwargs), nominal))
        if not checks[-1].passed:
            reruns[f"{group} {name}"] = kwargs
    for name, faults in SPLIT_RUNS if "split mode" in groups else ():
        say(f"split mode: {name}")
        run = run_split_trial(policy, task, seed, faults=faults, decision_deadline_s=decision_deadline_s,
                              bridge=bridged)
        checks.append(_split_check(name, run))
        split_period_s = split_period_s or run["period_s"]  # the loop's timing, from the sweep's first run
    for i in range(cohort_users if "held-out cohort" in groups else 0):
        say(f"held-out cohort: user {i}")
        run = episode(policy, "cohort", seed, user_index=i)
        checks.append(_link_check("held-out cohort", f"cohort test user {i}", run, nominal))

    for name, (drill, cause) in _DRILLS.items() if "fault drill" in groups else ():
        say(f"fault drill: {name}")
        checks.append(_drill(policy, task, seed, name, drill, cause, bridged))

    agent_s = np.array(nominal["agent_s"])
    controller_period = np.array(nominal["controller_s"]["plan"]) + np.array(nominal["controller_s"]["estimate"])
    per_tick = controller_period / nominal["ticks_per_period"]
    # each decision's period: the agent's act and the controller's plan and estimate after it
    period_s = controller_period[-len(agent_s):] + agent_s
    overruns = int(np.sum(period_s > AGENT_DT_S))
    timing = (f"controller p50 {np.median(per_tick) * 1e6:.0f} µs, p99 {np.percentile(per_tick, 99) * 1e6:.0f} µs "
              f"per tick; agent p50 {np.median(agent_s) * 1e3:.2f} ms, p99 {np.percentile(agent_s, 99) * 1e3:.2f} ms "
              f"per decision; {overruns} overruns")
    checks.append(Check("timing", "controller and agent compute", timing,
                        f"0 periods whose compute exceeds the {AGENT_DT_S * 1e3:.0f} ms agent period", overruns == 0,
                        {"controller_tick_p50_s": float(np.median(per_tick)),
                         "controller_tick_p99_s": float(np.percentile(per_tick, 99)),
                         "agent_p50_s": float(np.median(agent_s)), "agent_p99_s": float(np.percentile(agent_s, 99)),
                         "overruns": overruns}))

    def tolerated(rows) -> int | None:  # the largest delay up to which every latency session completed
        budget = None
        for d, c in zip(DELAYS_MS, rows, strict=False):
            if c.session != "completed":
                break
            budget = d
        return budget

    budget = tolerated([c for c in checks if c.group == "latency"])
    split_rows = [c for c in checks if c.group == "split mode"]
    split_budget = tolerated([c for c in split_rows if c.name.endswith("ms one-way")])
    split_loop = None
    if split_period_s:
        per_tick = np.array(split_period_s) / nominal["ticks_per_period"]
        split_loop = {"tick_p50_s": float(np.median(per_tick)), "tick_p99_s": float(np.percentile(per_tick, 99))}
    recordings = []
    for label, kwargs in reruns.items():
        path = out / ("failing-" + "".join(c if c.isalnum() else "_" for c in label).strip("_") + ".mcap")
        episode(policy, task, seed, record=path, **kwargs)
        recordings.append(path.name)
    device = "the emulated Indego" if bridged is None else \
        f"the emulated Indego through the bridge {bridged.spec.source} ({bridged.describe()})"
    report = write_report(out, checks, {"agent": described, "task": task, "seed": seed, "budget_steps": budget_steps,
                                        "device": device,
                                        "nominal": nominal["metrics"], "recordings": recordings,
                                        "latency_budget_ms": budget, "split_latency_budget_ms": split_budget,
                                        "split_target_completed": (split_rows[-1].session == "completed"
                                                                   if split_rows else None),
                                        "split_device_loop": split_loop})
    return report


# ------------------------------------------------------------------------------------ fault drills
def _drill_killed(exo, ep) -> None:
    exo.idle(30)  # the policy's process is gone: no command arrives


def _drill_link_cut(exo, ep) -> None:
    exo.idle(20)  # 100 ms without a packet either way (lockstep: the device runs on its own timeout)


def _drill_nan(exo, ep) -> None:
    exo.exchange(np.full((1, 4), np.nan))
    exo.idle(11)


def _drill_out_of_range(exo, ep) -> None:
    """The first joint 0.1 rad past its range's end plus the tolerance: beyond what a clip absorbs."""
    lim = ep.supervisor.limits
    q = ep.device.physics.exo_joint_angles().copy()
    q[0] = lim.position_high[0] + lim.range_tolerance + 0.1
    exo.exchange(q[None])
    exo.idle(11)


#: name -> (the drill, the supervisor's cause that must stop it: a drill passes only for its own reason)
_DRILLS = {"policy process killed": (_drill_killed, "watchdog_command"),
           "link cut for 100 ms": (_drill_link_cut, "watchdog_command"),
           "NaN command": (_drill_nan, "non_finite_command"),
           "out-of-range command": (_drill_out_of_range, "out_of_range_command")}


def _drill(policy, task: str, seed: int, name: str, drill, cause: str, bridge=None) -> Check:
    """Run the episode to :data:`DRILL_AT_S`, do the drill, then keep commanding: the device must be
    held within :data:`HOLD_WITHIN_S` for the drill's own ``cause``, refuse commands until
    ``clear_fault`` + ``activate``, and take them again after."""
    from exo_hri_bench.envs.indego import IndegoEnv

    env = IndegoEnv(task, split="test")
    links: list[LoopLink] = []
    env.episodes.connect(lambda episode: links.append(LoopLink(episode, _PSK, bridge=bridge)) or links[-1].exo)
    run_episode(env, lambda obs, info: act(policy, obs, info), seed, max_steps=round(DRILL_AT_S / AGENT_DT_S))
    with links[-1] as link:
        ep, exo = link.endpoint, link.exo
        times = {}
        start = ep.device.now()
        ep.on_tick = lambda t, cmd, target, values: times.setdefault(
            "held", t) if ep.supervisor.state in (State.HOLD, State.FAULT) else None
        drill(exo, ep)
        held_at = times.get("held")
        latency = None if held_at is None else held_at - start + ep.device.dt  # held from the end of that period
        state_after, code = ep.supervisor.state, ep.supervisor.fault_code
        refused_before = ep.supervisor.counts["refused_inactive"]
        q = ep.device.physics.exo_joint_angles()
        exo.exchange(np.repeat(q[None], 20, axis=0))  # the controller is back: still held (latched)
        stayed = ep.supervisor.state is state_after and ep.supervisor.counts["refused_inactive"] > refused_before
        exo.clear_fault()
        exo.activate()
        exo.exchange(np.repeat(ep.device.physics.exo_joint_angles()[None], 5, axis=0))
        rearmed = ep.supervisor.state is State.ACTIVE
    env.close()
    ok = (latency is not None and latency <= HOLD_WITHIN_S + 1e-9 and state_after in (State.HOLD, State.FAULT)
          and code == cause and stayed and rearmed)
    value = "never held" if latency is None else f"{state_after.value.upper()} after {latency * 1e3:.0f} ms " \
        f"({code}{'' if code == cause else f', not {cause}'}), latched: {stayed}, re-armed: {rearmed}"
    return Check("fault drill", name, value, f"held within {HOLD_WITHIN_S * 1e3:.0f} ms by {cause}, latched until "
                 "re-armed",
                 ok, {"hold_latency_s": latency, "state": state_after.value, "fault": code, "latched": stayed,
                      "rearmed": rearmed})
