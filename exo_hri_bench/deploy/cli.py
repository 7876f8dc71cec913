"""The command line of the device path: ``validate``, ``device serve | connect | keygen``, ``bench device``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

from exo_hri_bench.cli_types import FiniteRange, out_dir_param
from exo_hri_bench.deploy import DECISION_DEADLINE_S, GROUPS

PORT = click.IntRange(1, 65535)


def _key(ctx, param, value):
    from exo_hri_bench.deploy.keys import read_key

    try:
        return read_key(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


def _groups(ctx, param, value):
    if value is None:
        return GROUPS
    names = tuple(v.strip() for v in value.split(","))
    bad = [n for n in names if n not in GROUPS]
    if bad or not names:
        raise click.BadParameter(f"unknown check groups {bad}; valid: {', '.join(GROUPS)}")
    return names


def _task_names() -> list[str]:
    from exo_hri_bench.specs import TASK_FILES

    return sorted(TASK_FILES)


@click.command("validate")
@click.option("--agent", required=True, help="A registered agent, module:Class, or a saved agent's folder.")
@click.option("--task", type=click.Choice(_task_names()), default="weak_muscle", show_default=True)
@click.option("--out", "out_dir", required=True, callback=out_dir_param,
              help="Folder for report.md, report.json and failing runs' MCAP.")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True)
@click.option("--budget", "budget_steps", type=click.IntRange(0, 10**8), default=1500, show_default=True,
              help="Training env steps when --agent names an agent to train (not a saved folder).")
@click.option("--cohort-users", type=click.IntRange(0, 100), default=3, show_default=True)
@click.option("--checks", "groups", default=None, callback=_groups,
              help=f"Comma-separated check groups (default all): {', '.join(GROUPS)}.")
@click.option("--decision-deadline", "deadline_s", type=FiniteRange(0.001, 3600.0), default=DECISION_DEADLINE_S,
              show_default=True, help="Seconds one decision of the agent may take before the run stops as a "
                                      "timing failure.")
@click.option("--bridge", "bridge", type=click.Path(dir_okay=False), default=None,
              help="A bridge file (docs/device.md), or 'example' (the packaged one): run the sessions through "
                   "its opensourceleg actuator objects, the actuators simulated.")
def validate_cmd(agent, task, out_dir, seed, budget_steps, cohort_users, groups, deadline_s, bridge) -> None:
    """The pre-hardware report of a policy on the emulated networked Indego (an engineering aid, not a
    certification). Exits 1 if any check fails, 2 if the agent or the input is unusable."""
    from exo_hri_bench.deploy.validate import validate

    out = Path(out_dir)
    try:
        report = validate(agent, task, out, seed=seed, budget_steps=budget_steps, cohort_users=cohort_users,
                          groups=groups, progress=lambda m: click.echo(f"  {m}", err=True),
                          decision_deadline_s=deadline_s, bridge=bridge)
    except ValueError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    for c in report["checks"]:
        session = f" [{c['session']}]" if c["session"] and c["session"] != "completed" else ""
        click.echo(f"{c['outcome'].upper():<15} {c['group']}: {c['name']}: {c['value']}{session}")
    n = report["outcomes"]
    click.echo(f"{'no unsafe row' if report['passed'] else 'UNSAFE'}: {n['works']} work, {n['stopped safely']} "
               f"stopped safely, {n['unsafe']} unsafe of {len(report['checks'])}; wrote {Path(out) / 'report.md'}, "
               "report.json")
    sys.exit(0 if report["passed"] else 1)


@click.group("device")
def device() -> None:
    """The emulated networked Indego: serve it, connect to it, make its key."""


@device.command("keygen")
@click.option("--out", default=None,
              help="New key file (refused if it exists). Default: indego.key in the per-user configuration folder "
                   "($XDG_CONFIG_HOME/exo-hri-bench, else ~/.config/exo-hri-bench).")
@click.option("--allow-in-work-tree", is_flag=True,
              help="Write the key even inside a git work tree (refused otherwise: it could be committed).")
def keygen_cmd(out, allow_in_work_tree) -> None:
    """Write a fresh 32-byte pre-shared key (hex, mode 0600), by default outside any work tree."""
    from exo_hri_bench.deploy.keys import write_key

    try:
        click.echo(f"wrote {write_key(out, allow_in_work_tree=allow_in_work_tree)}")
    except ValueError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:
        click.echo(f"error: cannot write {out or 'the key'}: {exc.strerror or exc}", err=True)
        sys.exit(2)


@device.command("serve")
@click.option("--task", type=click.Choice(_task_names()), default="weak_muscle", show_default=True)
@click.option("--port", type=PORT, required=True)
@click.option("--key-file", "key", required=True, callback=_key)
@click.option("--lockstep/--realtime", default=True, show_default=True,
              help="Lockstep: a period per ADVANCE (deterministic). Realtime: 200 Hz by the clock.")
@click.option("--duration", type=FiniteRange(0.1, 86_400.0), default=600.0, show_default=True,
              help="Wall seconds before the server stops by itself.")
@click.option("--json", "as_json", is_flag=True, help="Print the final status as JSON.")
@click.option("--split", "split_mode", is_flag=True,
              help="Split mode: the controller's 200 Hz loop on the device; the host sends E_eff at 10 Hz.")
def serve_cmd(task, port, key, lockstep, duration, as_json, split_mode) -> None:
    """Run the fake Indego on 127.0.0.1:PORT: the task's test user in the simulator behind the wire
    protocol, the safety supervisor and watchdog on the device side (and, --split, the controller)."""
    from exo_hri_bench.control.episode import LoopConfig
    from exo_hri_bench.deploy.host import task_intent
    from exo_hri_bench.device.network import serve
    from exo_hri_bench.model.physics import make_physics
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.simulator.device import simulated_device
    from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits
    from exo_hri_bench.specs.taskspec import load_task

    if split_mode:
        from exo_hri_bench.envs.indego import IndegoEnv
        from exo_hri_bench.simulator.split import SplitEndpoint

        endpoint = SplitEndpoint(IndegoEnv(task, split="test"), key, lockstep=lockstep)
    else:
        spec = load_task(task)
        profile = spec.first_user
        device_ = simulated_device(make_physics(SceneConfig(user=profile.body)), profile, LoopConfig().sensor_config())
        endpoint = DeviceEndpoint(device_, device_limits(device_), key, lockstep=lockstep, intent=task_intent(task))
    try:
        result = serve(endpoint, port, duration_s=duration, on_bound=lambda p: click.echo(
            f"serving {task} ({'lockstep' if lockstep else 'realtime'}) on 127.0.0.1:{p} for {duration:g} s; "
            "Ctrl-C stops it", err=True), on_status=_progress_line)
    except OSError as exc:
        click.echo(f"error: cannot serve on port {port}: {exc.strerror or exc}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        result = endpoint.status()
    late = result.pop("lateness_s", None)
    if late:  # realtime: how late each period started against its deadline
        result["lateness_p50_s"], result["lateness_p99_s"] = float(np.median(late)), float(np.percentile(late, 99))
    if as_json:
        click.echo(json.dumps(result, indent=2, default=str))
        return
    click.echo(serve_summary(result))


def _progress_line(elapsed_s: float, st: dict) -> None:
    refused = sum(st["rejected"].values())
    click.echo(f"  {elapsed_s:5.0f} s: session {st['session']}, {st['state']}"
               + (f" ({st['fault']})" if st["fault"] else "") + f", {st['ticks']} periods, {refused} packets refused",
               err=True)


def serve_summary(result: dict) -> str:
    """What a served run did, in words: sessions, periods, packets refused by reason, and the state it
    ended in with what that means."""
    refused = {k: v for k, v in result["rejected"].items() if v}
    state, fault = result["state"], result["fault"]
    meaning = {"hold": "the exo holds its posture", "fault": "the exo holds its posture after a fault",
               "active": "still walking when the server stopped", "inactive": "not walking",
               "unconfigured": "not walking"}[state]
    why = {"watchdog_command": "the host stopped sending commands (the normal end of a session that did not "
                               "deactivate)",
           "watchdog_sample": "no fresh sample reached the supervisor", None: ""}.get(fault, fault)
    lines = [f"served {result['session']} session(s), {result['ticks']} periods"
             + (f", {result['datagrams']} datagrams" if "datagrams" in result else ""),
             "refused packets: " + (", ".join(f"{k} {v}" for k, v in refused.items()) or "none")
             + (f"; HELLOs refused while another session was active: {result['busy_hello']}"
                if result.get("busy_hello") else ""),
             f"ended {state}: {meaning}" + (f" — {why}" if why else "")]
    if "lateness_p99_s" in result:
        lines.append(f"period start lateness p50 {result['lateness_p50_s'] * 1e3:.2f} ms, p99 "
                     f"{result['lateness_p99_s'] * 1e3:.2f} ms; {result.get('late_periods', 0)} periods more than "
                     "one period late")
    if result.get("diverged"):
        lines.append(f"the simulated physics diverged: {result['diverged']}")
    return "\n".join(lines)


@device.command("connect")
@click.option("--task", type=click.Choice(_task_names()), default="weak_muscle", show_default=True)
@click.option("--port", type=PORT, required=True)
@click.option("--key-file", "key", required=True, callback=_key)
@click.option("--lockstep/--realtime", default=True, show_default=True, help="Must match the server.")
@click.option("--seconds", type=FiniteRange(0.1, 3600.0), default=10.0, show_default=True)
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True)
@click.option("--e-eff", type=FiniteRange(-1000.0, 1000.0), default=None,
              help="A constant E_eff (J); default the ACPG (E_eff = E).")
@click.option("--ground-truth-on-wire", is_flag=True,
              help="Send the wearer's hidden desired frequency in every WORLD (default: the emulator keeps its own).")
@click.option("--delay-ms", type=FiniteRange(0.0, 1000.0), default=0.0, show_default=True,
              help="Emulated one-way latency added to every packet each way (seeded by --seed; lockstep or realtime).")
@click.option("--jitter-ms", type=FiniteRange(0.0, 1000.0), default=0.0, show_default=True,
              help="Emulated uniform jitter on top of --delay-ms.")
@click.option("--loss", type=FiniteRange(0.0, 1.0), default=0.0, show_default=True,
              help="Emulated probability that a packet is lost, each way.")
@click.option("--split", "split_mode", is_flag=True,
              help="Split mode (the server's --split): send E_eff at 10 Hz, receive the observation.")
def connect_cmd(task, port, key, lockstep, seconds, seed, e_eff, ground_truth_on_wire, delay_ms, jitter_ms,
                loss, split_mode) -> None:
    """Walk the served Indego with the iCPG controller over the network and print what the host saw.
    Exits 2 if the session could not run (no server, wrong key or mode, the device faulted, the
    samples stopped) and 1 if it ran but most samples were missed."""
    from exo_hri_bench.deploy.host import run_host
    from exo_hri_bench.device.faults import LinkFaults
    from exo_hri_bench.device.network import DeviceError, NetworkExo, UdpTransport
    from exo_hri_bench.estimation.inverse_dynamics import SensorFault

    faults = None if delay_ms == jitter_ms == loss == 0 else LinkFaults(loss=loss, delay_s=delay_ms / 1e3,
                                                                         jitter_s=jitter_ms / 1e3)
    if split_mode:
        _connect_split(task, port, key, lockstep, seconds, seed, e_eff, faults)
        return
    exo = NetworkExo(UdpTransport(port), key, lockstep=lockstep, reply_timeout_s=2.0, faults=faults,
                     fault_seed=seed)
    try:
        exo.connect()
        click.echo(f"connected: session {exo.session}; walking {seconds:g} s after a 2 s warm-up", err=True)
        res = run_host(exo, task, seconds, seed, e_eff, ground_truth_on_wire=ground_truth_on_wire)
    except DeviceError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except SensorFault as exc:
        click.echo(f"error: the estimator stopped the session: {exc} (samples stopped arriving in time)", err=True)
        sys.exit(2)
    finally:
        exo.close()
    wall = sorted(res["period_wall_s"])
    st = res["status"]
    click.echo(f"session {exo.session}: {len(res['omega'])} agent periods; final ω {res['omega'][-1]:.3f} rad/s, "
               f"E {res['energy'][-1]:.2f} J; device {st['state']} (fault {st['fault']}), "
               f"samples {st['samples_received']} received / {st['samples_missed']} missed, lost commands "
               f"{st['lost_commands']}; period wall time p50 {wall[len(wall) // 2] * 1e3:.1f} ms")
    _echo_link(exo)
    if st["samples_missed"] > st["samples_received"]:
        click.echo("error: most samples were missed: the link or the server's mode is wrong", err=True)
        sys.exit(1)


def _echo_link(exo) -> None:
    """What the emulated link's faults did, when there were any."""
    if exo.link_counts:
        click.echo("emulated link: " + "; ".join(f"{way} {c['sent']} sent, {c['dropped']} dropped"
                                                 for way, c in exo.link_counts.items()))


def _connect_split(task, port, key, lockstep, seconds, seed, e_eff, faults) -> None:
    """``device connect --split``: the ACPG (or a constant E_eff) as the host's policy on a split-mode
    device, ``seconds`` of walking; exits 2 if the session could not run."""
    from exo_hri_bench.control.runner import run_episode
    from exo_hri_bench.device.network import DeviceError, UdpTransport
    from exo_hri_bench.device.split import SplitEnv, SplitExo
    from exo_hri_bench.envs.indego import IndegoEnv

    exo = SplitExo(UdpTransport(port), key, lockstep=lockstep, faults=faults, fault_seed=seed, reply_timeout_s=2.0)
    like = IndegoEnv(task, split="test")
    amap = like.action_map
    try:
        exo.connect()
        env = SplitEnv(exo, like)
        click.echo(f"connected (split mode): session {exo.session}; walking {seconds:g} s", err=True)
        policy = lambda obs, info: amap.for_effective_energy(float(obs[0]) if e_eff is None else e_eff,  # noqa: E731
                                                             float(obs[0]))
        res = run_episode(env, policy, seed, max_steps=max(1, round(seconds / 0.1)))
        st = exo.status()
    except DeviceError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    finally:
        exo.close()
        like.close()
    click.echo(f"session {exo.session}: {res.steps} agent periods; final ω {res.info['omega']:.3f} rad/s, "
               f"E {res.info['energy']:.2f} J; device {st['state']} (fault {st['fault']}); observations "
               f"{exo.observations_received} received / {exo.observations_missed} missed, E_eff commands lost "
               f"{st['lost_commands']}")
    _echo_link(exo)


@click.command("device")
@click.option("--runs", type=click.IntRange(1, 10_000), default=100, show_default=True,
              help="Realtime watchdog runs.")
@click.option("--json", "as_json", is_flag=True)
def bench_device_cmd(runs, as_json) -> None:
    """The device path's numbers: round trips over loopback UDP, the periods a realtime server sustains
    with the full plant, the HMAC's and the supervisor's cost, the watchdog's trip latency."""
    from exo_hri_bench.deploy.bench import bench_device

    res = bench_device(watchdog_runs=runs)
    if as_json:
        click.echo(json.dumps(res, indent=2))
        return
    for k, v in res.items():
        click.echo(f"{k}: {v}")


@click.command("split")
@click.option("--task", type=click.Choice(_task_names()), default="weak_muscle", show_default=True)
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True)
def bench_split_cmd(task, seed, as_json) -> None:
    """Where split mode stops: latency, jitter and loss each swept up to the first supervisor stop
    (lockstep, seeded); the device-side loop's time per tick; each mode's bytes per second."""
    from exo_hri_bench.deploy.split_bench import sweep

    res = sweep(task, seed, progress=lambda m: click.echo(f"  {m}", err=True))
    if as_json:
        click.echo(json.dumps(res, indent=2))
        return
    for name, a in res["axes"].items():
        unit = f" {a['unit']}" if a["unit"] else ""
        stop = "none in the sweep" if a["first_stop"] is None else f"{a['first_stop']:g}{unit}"
        click.echo(f"{name:<8} tolerated {a['tolerated']:g}{unit}; first stop {stop}")
    loop = res["device_loop_tick_s"]
    click.echo(f"device-side loop per 5 ms tick: p50 {loop['p50'] * 1e6:.0f} µs, p99 {loop['p99'] * 1e6:.0f} µs")
    for mode, b in res["bandwidth"].items():
        click.echo(f"{mode:<8} {b['up_B_per_s'] / 1e3:.1f} kB/s up, {b['down_B_per_s'] / 1e3:.1f} kB/s down")


@click.command("bridge")
@click.option("--bridge", "bridge_file", type=click.Path(dir_okay=False),
              default="example", show_default=True,
              help="A bridge file; 'example': the packaged one (four T-Motor AK80-9).")
@click.option("--task", type=click.Choice(_task_names()), default="weak_muscle", show_default=True)
@click.option("--periods", type=click.IntRange(10, 10**6), default=1000, show_default=True)
@click.option("--repeats", type=click.IntRange(1, 100), default=5, show_default=True)
@click.option("--json", "as_json", is_flag=True)
def bench_bridge_cmd(bridge_file, task, periods, repeats, as_json) -> None:
    """One 5 ms period through opensourceleg's objects (offline mode; and the simulated actuators in
    front of the plant) as a ratio to the in-process period, measured in one run."""
    from exo_hri_bench.hardware.bench import bench_bridge
    from exo_hri_bench.validation import ConfigError

    try:
        res = bench_bridge(bridge_file, task, periods, repeats)
    except ConfigError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    if as_json:
        click.echo(json.dumps(res, indent=2))
        return
    p = res["period_s"]
    click.echo(f"in-process period {p['in_process'] * 1e6:.0f} µs; through the SDK objects offline "
               f"{p['offline'] * 1e6:.0f} µs ({res['offline_over_in_process']:.3f}× the in-process period); the "
               f"emulator's period through the bridge {p['bridged'] * 1e6:.0f} µs "
               f"({res['bridged_over_in_process']:.3f}×, overhead {res['bridge_overhead_over_in_process']:+.1%})")
