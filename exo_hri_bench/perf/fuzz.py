"""Hostile input, generated: actions, task files, user and scene configs, CLI arguments, commands run
to completion, and datagrams against a live device server.

Each *surface* is a hypothesis strategy of picklable cases and a function that feeds one case to the
library and says what happened:

* ``ok`` — accepted, and every number that came out is finite;
* ``clear_error`` — refused with a :class:`~exo_hri_bench.validation.ConfigError`, a click usage
  error, or a ``ValueError`` / ``RuntimeError`` raised by this package's own code (a message naming
  what is wrong), and the object refusing it still works afterwards;
* ``uncaught`` — any other exception (a ``TypeError`` from deep inside, a ``MemoryError``, …);
* ``silent_nan`` — accepted, but a NaN or inf came out;
* ``hang`` — a case ran past its time limit; ``crash`` — the process running it died (a signal);
* ``out_of_bounds`` — a config was accepted with a value outside the physical bounds this harness
  keeps on its own (:data:`PHYSICAL_BOUNDS`, an oracle independent of the validators);
* ``unauthenticated`` — (packet surface) a command the host never sent reached the supervisor;
  ``session_lost`` — the authenticated session did not go on after the hostile datagrams.

The ``command`` surface runs whole commands on tiny configurations (an episode of a few steps, a
rollout without video, key files, a connect to nowhere, a board to verify) in a scratch folder; the
``packet`` surface keeps a lockstep ``device serve`` on 127.0.0.1 in the worker with one host armed,
sends each case's datagrams (random bytes, captured packets mutated, replayed or truncated, packets
under a wrong key), then has the host run a period and checks the two verdicts above.

:func:`fuzz` runs cases in a child process (so a crash or hang is counted, not suffered) whose
address space is capped, so an unbounded allocation fails there instead of exhausting the machine.
The tests draw a few hundred cases from the same strategies (``tests/test_fuzz.py``);
``exo-hri-bench bench fuzz`` draws ten thousand and more.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import os
import tempfile
import time
import traceback
from collections import Counter
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

OUTCOMES = ("ok", "clear_error", "uncaught", "silent_nan", "hang", "crash", "out_of_bounds", "unauthenticated",
            "session_lost")
#: Outcomes that are findings (the target of ``bench fuzz`` is zero of each).
BAD = ("uncaught", "silent_nan", "hang", "crash", "out_of_bounds", "unauthenticated", "session_lost")
SURFACES = ("action", "task_file", "config", "cli", "command", "packet")
#: What a person and a device can physically be, kept here apart from the validators (an oracle): a
#: config the library accepts with a value outside these is a finding. (attribute path, low, high)
PHYSICAL_BOUNDS = (
    ("body.height_m", 1.4, 2.1),  # adults the Indego can fit, with margin
    ("body.mass_kg", 30.0, 200.0),
    ("body.strength", 0.005, 3.0),  # below 0.5 % a muscle is paralysed; above 3× no athlete
    ("band_rad_s", 0.005, 1.0),  # rad/s: steadier than any gait, or wider than walking's range
    ("effort_nm", 0.0, 500.0),  # N·m: above any hip's peak isometric torque
    ("reaction_delay_s", 0.0, 3.0),
)
#: The child's address-space cap (bytes): ten times what a physics env needs.
MEMORY_CAP_BYTES = 6 * 2**30
#: Where this project's own code lives: an error raised there is a deliberate refusal with a message.
_OWN_DIRS = (str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parents[2] / "baselines"))


# ----------------------------------------------------------------------------------- strategies
def strategies() -> dict[str, Any]:
    """The hypothesis strategy of each surface (imported lazily: hypothesis is a dev dependency)."""
    from hypothesis import strategies as st

    finite = st.floats(allow_nan=False, allow_infinity=False)
    number = st.one_of(finite, st.floats(), st.integers(-10**6, 10**6), st.sampled_from(
        [0, 1, -1, 1e-300, 1e300, -1e300, 1e6, 1e-6, 0.5, 2.0]))
    scalar = st.one_of(number, st.booleans(), st.none(), st.text(max_size=6), st.sampled_from(["1.5", "nan", ""]))
    json_value = st.recursive(scalar, lambda c: st.one_of(st.lists(c, max_size=4),
                                                            st.dictionaries(st.text(max_size=8), c, max_size=4)),
                              max_leaves=12)

    action = st.one_of(
        finite.map(lambda x: [x]), st.floats(width=32).map(lambda x: np.array([x], np.float32)), scalar,
        st.lists(number, max_size=4), st.complex_numbers(max_magnitude=1e3),
        st.sampled_from([np.zeros((1, 1, 1)), np.array([1], np.int64), np.array([True]), np.array(["0.5"]),
                         np.array([[0.5]]), np.array([], float), np.array([0.1], object)]),
    )
    actions = st.tuples(st.sampled_from(["paper", "indego"]), st.lists(action, min_size=1, max_size=4))

    def mutate(doc: dict, path: list, value) -> str:
        target = doc
        for key in path[:-1]:
            target = target[key]
        if value is _DELETE:
            del target[path[-1]]
        else:
            target[path[-1]] = value
        return json.dumps(doc)

    task_docs = {name: json.loads(text) for name, text in _task_texts().items()}
    paths = [(name, p) for name, doc in task_docs.items() for p in _leaf_paths(doc)]
    mutation = st.tuples(st.sampled_from(paths), st.one_of(scalar, json_value, st.just(_DELETE)))
    # plausible edits: a number of a shipped file scaled, so most are accepted and reach the physics
    numeric = [(n, p) for n, p in paths if isinstance(_at(task_docs[n], p), int | float)
               and not isinstance(_at(task_docs[n], p), bool)]
    factors = [0.0, 0.1, 0.5, 0.9, 0.99, 1.01, 1.1, 2.0, 10.0, -1.0]
    scaled = st.tuples(st.sampled_from(numeric), st.sampled_from(factors))
    task_file = st.one_of(
        mutation.map(lambda m: (m[0][0], mutate(json.loads(json.dumps(task_docs[m[0][0]])), m[0][1], m[1]))),
        scaled.map(lambda m: (m[0][0], mutate(json.loads(json.dumps(task_docs[m[0][0]])), m[0][1],
                                              _at(task_docs[m[0][0]], m[0][1]) * m[1]))),
        st.tuples(st.sampled_from(sorted(task_docs)), json_value.map(json.dumps)),
        st.tuples(st.sampled_from(sorted(task_docs)), st.sampled_from(
            ["null", "42", '"x"', "[]", "{", "\x00", "[" * 5000 + "]" * 5000, '{"name": NaN}'])),
    )

    def near(low: float, high: float):  # values around a plausible range, its edges and beyond
        return st.one_of(number, st.floats(low, high), st.sampled_from([low, high]))

    body_fields = {"height_m": near(1.5, 1.95), "mass_kg": near(30, 160), "strength": near(0, 3.5), "sex": st.one_of(
        scalar, st.sampled_from(["male", "female"]))}
    profile_fields = {"effort_nm": near(0, 600), "band_rad_s": near(0, 1.2), "reaction_delay_s": near(0, 2.5),
                      "pulse_period_s": near(0, 12), "pulse_duration_s": near(0, 12), "rate_hz": near(0, 250),
                      "neural_delay_s": near(0, 0.3), "effort_weight": near(0, 1.2)}
    scene_fields = {"cuff_stiffness": near(0, 3e4), "cuff_damping": near(0, 1.2e3), "belt_stiffness": near(0, 3e4),
                    "body_weight_support": near(0, 1), "timestep": near(1e-4, 0.012)}
    config = st.one_of(
        st.tuples(st.just("profile"), st.fixed_dictionaries({}, optional={
            **profile_fields, "body": st.fixed_dictionaries({}, optional=body_fields)})),
        st.tuples(st.just("scene"), st.fixed_dictionaries({}, optional={
            **scene_fields, "user": st.fixed_dictionaries({}, optional=body_fields)})),
    )

    words = st.lists(st.one_of(st.sampled_from(_CLI_WORDS), st.text(max_size=8), number.map(str)),
                     min_size=1, max_size=7)
    # a real command with some of its options and values drawn from numbers and words
    option_value = st.tuples(st.sampled_from([o for o in _CLI_WORDS if o.startswith("--")]),
                             st.one_of(number.map(str), st.sampled_from(_CLI_WORDS)))
    structured = st.tuples(st.sampled_from(_CLI_COMMANDS), st.lists(option_value, max_size=3)).map(
        lambda c: [*c[0], *[w for pair in c[1] for w in pair]])
    cli = st.one_of(words, structured)

    def tiny(template: list) -> Any:  # a command whose slots are drawn: sometimes sane, sometimes not
        return st.tuples(*[st.just(w) if isinstance(w, str) else w for w in template]).map(list)

    def mostly(good: list, bad: Any) -> Any:  # three in four draws valid, so that commands run to the end
        return st.one_of(st.sampled_from(good), st.sampled_from(good), st.sampled_from(good), bad)

    task = mostly(sorted(task_docs)[:5], st.sampled_from(["", "weak", "../x", "cohort "]))
    small = mostly(["1", "2", "3"], st.sampled_from(["0", "-1", "1e9", "nan", "x", "3.5"]))
    agent = mostly(["acpg", "constant", "random", "baselines.acpg:ACPGAgent"],
                   st.sampled_from(["os:system", "json:JSONDecoder", "a:b:c", "nope", "."]))
    value = mostly(["1.75", "80", "0.5", "1.0"], st.one_of(number.map(str), st.sampled_from(["nan", "inf", "-0", ""])))
    command = st.one_of(
        tiny(["model", "info", "--height", value, "--mass", value, "--strength", value, "--json"]),
        tiny(["bench", "env", "--task", task, "--episodes", small, "--steps", small, "--seed", small, "--json"]),
        tiny(["bench", "push", "--task", task, "--duration", value, "--json"]),
        tiny(["rollout", "--task", task, "--agent", agent, "--out", st.sampled_from(["o", "", "/proc/x", "k.key"]),
              "--no-video", "--seed", small]),
        tiny(["device", "keygen", "--out", st.sampled_from(["new.key", "k.key", "", "/proc/k", "d/"])]),
        tiny(["device", "connect", "--port", st.sampled_from(["1", "9", "65535", "0", "x"]), "--key-file",
              st.sampled_from(["k.key", "/dev/zero", "/dev/urandom", "missing", "."]), "--seconds",
              st.sampled_from(["0.1", "nan", "1e9"])]),
        tiny(["leaderboard", "--verify", small, "--out", st.sampled_from(["o", "", "k.key"])]),
        tiny(["validate", "--agent", st.sampled_from(["os:system", "json:JSONDecoder", "a:b:c", "nope", "."]),
              "--out", "o"]),  # (a real agent's full report takes minutes: tests/test_validate.py runs it)
    )
    datagram = st.tuples(st.sampled_from(["random", "flip", "replay", "truncate", "forge"]),
                         st.integers(0, 2**31), st.integers(0, 2**31))
    packet = st.lists(datagram, min_size=1, max_size=8)
    return {"action": actions, "task_file": task_file, "config": config, "cli": cli, "command": command,
            "packet": packet}


_DELETE = "<delete>"
#: Words the CLI fuzzer combines: commands, options and a few values.
_CLI_WORDS = ["reproduce", "rollout", "leaderboard", "model", "info", "render", "bench", "env", "push", "behaviour",
              "physics", "integrator", "estimator", "--seed", "-1", "--out", "", "x.txt", "--agents", "acpg,acpg",
              "--tasks", "weak_muscle", "--scenario", "weak", "--height", "--mass", "--strength", "--episodes",
              "--steps", "--duration", "--json", "--task", "--trials", "0", "1e309", "nan", "--budget",
              "--address", "127.0.0.1:1", "--backend", "ray", "--workers", "--camera", "validate", "device",
              "serve", "connect", "keygen", "--port", "70000", "--key-file", "--checks", "--agent", "--lockstep",
              "--realtime", "--save-agents"]


_CLI_COMMANDS = [["model", "info"], ["leaderboard", "--agents", "acpg", "--tasks", "weak_muscle", "--out", "o"],
                 ["device", "serve", "--port", "9870", "--key-file", "k"],
                 ["validate", "--agent", "acpg", "--out", "o"],
                 ["reproduce", "--scenario", "weak", "--out", "o"], ["bench", "env"], ["rollout", "--task", "cohort",
                                                                                        "--out", "o"]]


def _at(doc: Any, path: list) -> Any:
    for key in path:
        doc = doc[key]
    return doc


def _task_texts() -> dict[str, str]:
    from exo_hri_bench.specs import TASK_FILES

    root = resources.files("exo_hri_bench.tasks")
    texts = {name: root.joinpath("indego", f).read_text() for name, f in TASK_FILES.items()}
    texts |= {f"paper_{n}": root.joinpath("paper", f"{n}.json").read_text() for n in ("weak", "strong")}
    return texts


def _leaf_paths(doc: Any, prefix: tuple = ()) -> list[list]:
    out = [list(prefix)] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _leaf_paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _leaf_paths(v, prefix + (i,))
    return out


# ------------------------------------------------------------------------------ running a case
_ENVS: dict[str, Any] = {}


def _env(kind: str):
    if kind not in _ENVS:
        if kind == "paper":
            from exo_hri_bench.envs.paper import PaperEnv

            _ENVS[kind] = PaperEnv("weak")
        else:
            from exo_hri_bench.envs.indego import IndegoEnv

            _ENVS[kind] = IndegoEnv("weak_muscle")
    return _ENVS[kind]


def _finite(*values: Any) -> bool:
    for v in values:
        if isinstance(v, dict):
            if not _finite(*v.values()):
                return False
        elif isinstance(v, list | tuple | np.ndarray):
            arr = np.asarray(v, dtype=object).ravel()
            if not all(_finite(x) for x in arr):
                return False
        elif isinstance(v, float | np.floating) and not math.isfinite(v):
            return False
    return True


def _run_episode_steps(env, actions: list, seed: int = 0) -> str:
    """Step ``env`` with ``actions``: a refused action must leave the env working (a valid step after it)."""
    obs, info = env.reset(seed=seed)
    outcome = "ok"
    for a in actions:
        try:
            obs, r, term, trunc, info = env.step(a)
        except ValueError as exc:
            if not _ours(exc):
                raise
            outcome = "clear_error"
            obs, r, term, trunc, info = env.step(np.array([0.1], np.float32))  # nothing was lost
        if not _finite(obs, r):
            return "silent_nan"
        if term or trunc:
            obs, info = env.reset(seed=seed)
    return outcome


def _ours(exc: BaseException) -> bool:
    """Raised by this project's own code (its last frame in exo_hri_bench or baselines), not deep in a library."""
    tb = traceback.extract_tb(exc.__traceback__)
    return bool(tb) and tb[-1].filename.startswith(_OWN_DIRS)


def run_case(surface: str, case: Any) -> str:
    """Feed one case to the library; returns its outcome (one of :data:`OUTCOMES` but hang/crash)."""
    return classify(surface, case)[0]


def classify(surface: str, case: Any) -> tuple[str, str]:
    """:func:`run_case`'s outcome and, for an uncaught exception, its type, message and last frame."""
    import click

    from exo_hri_bench.validation import ConfigError

    try:
        return _RUNNERS[surface](case), ""
    except ConfigError:
        return "clear_error", ""
    except click.exceptions.ClickException:
        return "clear_error", ""
    except (ValueError, RuntimeError) as exc:
        return ("clear_error", "") if _ours(exc) else ("uncaught", _describe(exc))
    except Exception as exc:
        return "uncaught", _describe(exc)


def _describe(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {tb[-1].filename}:{tb[-1].lineno}" if tb else ""
    return f"{type(exc).__name__}: {str(exc)[:200]}{where}"


def _action_case(case) -> str:
    kind, actions = case
    return _run_episode_steps(_env(kind), actions)


def _task_file_case(case) -> str:
    name, text = case
    if name.startswith("paper_"):
        from exo_hri_bench.envs.paper import PaperEnv
        from exo_hri_bench.specs.scenarios import parse_paper_scenario

        env = PaperEnv(parse_paper_scenario(text, source="fuzz.json"))
    else:
        from exo_hri_bench.specs.taskspec import parse_task
        from exo_hri_bench.suite.indego import make_from_spec

        spec = parse_task(text, source="fuzz.json")
        for profile in (spec.user, *spec.heldout_users):
            if profile is not None and _outside_physics(profile):
                return "out_of_bounds"
        dm_env = make_from_spec(spec, {"split": "test"})
        ts = dm_env.reset()
        for _ in range(3):
            ts = dm_env.step([0.1])
            if not _finite(ts.observation, ts.reward):
                return "silent_nan"
        dm_env.physics.free()
        return "ok"
    return _run_episode_steps(env, [np.array([0.0], np.float32)] * 3)


def _config_case(case) -> str:
    from exo_hri_bench.model.anthropometry import UserConfig
    from exo_hri_bench.model.physics import make_physics
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.user.profile import UserProfile
    from exo_hri_bench.validation import from_dict

    kind, data = case
    if kind == "profile":
        profile = UserProfile.from_dict(data, source="fuzz")
        if _outside_physics(profile):
            return "out_of_bounds"
        scene = SceneConfig(user=profile.body)
    else:
        d = dict(data)
        if "user" in d:
            d["user"] = UserConfig.from_dict(d["user"], source="fuzz user")
        scene = from_dict(SceneConfig, d, source="fuzz")
    physics = make_physics(scene)
    if kind == "profile":  # the user acting on the physics, in the device loop: a few redundancy solves
        from exo_hri_bench.control.episode import Episode, LoopConfig
        from exo_hri_bench.control.runner import run_episode
        from exo_hri_bench.icpg.rewards import RewardConfig

        run_episode(Episode(physics, profile, LoopConfig(warmup_s=0.0), RewardConfig()), lambda obs, info: 0.0, 0,
                    {"schedule": (2.0,), "segment_s": 0.2})
    else:
        for _ in range(50):
            physics.step()
    ok = _finite(physics.data.qpos.tolist(), physics.data.qvel.tolist())
    physics.free()
    return "ok" if ok else "silent_nan"


def _cli_case(argv: list[str]) -> str:
    """Parse the arguments as the CLI does (every check and callback, in a scratch folder); the cheap
    commands then run for real (``model info``; the leaderboard's name checks)."""
    import click

    if _CLI_PARSER is None:
        raise RuntimeError("the cli surface needs the CLI's parser: set_cli_parser(exo_hri_bench.cli.parse_command)")
    with _scratch_folder():
        try:
            ctx = _CLI_PARSER(argv)
            if ctx.command.name == "leaderboard":
                from exo_hri_bench.leaderboard import validate_names

                validate_names(ctx.params["agents"], ctx.params["tasks"])
            elif ctx.command.name == "info":
                ctx.command.invoke(ctx)
            return "ok"
        except click.exceptions.Exit as exc:  # --help: printed, exit 0
            return "ok" if exc.exit_code == 0 else "uncaught"
        except SystemExit as exc:  # the CLI's own error exit (rc 2) after its message
            return "clear_error" if exc.code == 2 else "uncaught"


@contextlib.contextmanager
def _scratch_folder():
    """Work in a fresh temporary folder, then go back to where we were."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(cwd)


def _outside_physics(profile) -> bool:
    """Whether an accepted profile holds a value outside :data:`PHYSICAL_BOUNDS` (a group's effective
    strength, global × group factor, counted as the body's strength)."""
    from exo_hri_bench.model.anthropometry import MUSCLE_GROUPS

    for path, low, high in PHYSICAL_BOUNDS:
        obj = profile
        for part in path.split("."):
            obj = getattr(obj, part)
        if not low <= float(obj) <= high:
            return True
    low, high = next((lo, hi) for path, lo, hi in PHYSICAL_BOUNDS if path == "body.strength")
    return any(not low <= profile.body.muscle_strength(g) <= high for g in MUSCLE_GROUPS)


def _command_case(argv: list[str]) -> str:
    """Run a whole command (``parse_command`` then the command itself) in a scratch folder holding a
    valid key file ``k.key``; a verdict exit (1: a check failed) is an outcome of the command, any
    exception that escapes it is uncaught."""
    import click

    if _CLI_PARSER is None:
        raise RuntimeError("the command surface needs the CLI's parser: set_cli_parser(...)")
    with _scratch_folder():
        fd = os.open("k.key", os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)  # a valid key file (64 hex digits)
        with os.fdopen(fd, "w") as f:
            f.write(os.urandom(32).hex() + "\n")
        try:
            ctx = _CLI_PARSER(argv)
            with ctx:
                ctx.command.invoke(ctx)
            return "ok"
        except click.exceptions.Exit as exc:
            return "ok" if exc.exit_code == 0 else "uncaught"
        except click.exceptions.ClickException:
            return "clear_error"
        except SystemExit as exc:
            return "clear_error" if exc.code == 2 else ("ok" if exc.code in (0, 1, None) else "uncaught")
        except Exception:  # noqa: BLE001  (a command must never let one out)
            return "uncaught"


class _PacketRig:
    """A lockstep device server on 127.0.0.1 (a thread of this worker) and one host armed on it; the
    packets the host sends are kept as material to mutate and replay."""

    def __init__(self) -> None:
        import socket
        import threading

        from exo_hri_bench.control.controller import IcpgController
        from exo_hri_bench.control.episode import LoopConfig
        from exo_hri_bench.device.network import NetworkExo, UdpTransport, serve
        from exo_hri_bench.model.physics import make_physics
        from exo_hri_bench.model.scene import SceneConfig
        from exo_hri_bench.simulator.device import simulated_device
        from exo_hri_bench.simulator.endpoint import DeviceEndpoint, device_limits
        from exo_hri_bench.specs.taskspec import load_task

        self.psk = os.urandom(32)
        spec, config = load_task("weak_muscle"), LoopConfig()
        device = simulated_device(make_physics(SceneConfig(user=spec.user.body)), spec.user, config.sensor_config())
        self.endpoint = DeviceEndpoint(device, device_limits(device), self.psk)
        self.applied: list = []
        self.endpoint.on_tick = lambda t, cmd, target, values: self.applied.append(cmd)
        ready, ports = threading.Event(), []
        self.server_error: list = []

        def run():
            try:
                # (silence_s: the harness may pause between cases longer than a host would)
                serve(self.endpoint, 0, on_bound=lambda p: (ports.append(p), ready.set()), silence_s=3600.0)
            except BaseException as exc:  # noqa: BLE001  (reported as session_lost)
                self.server_error.append(exc)

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()
        if not ready.wait(10):
            raise RuntimeError("the packet rig's server did not start")
        self.address = ("127.0.0.1", ports[0])
        self.host = NetworkExo(UdpTransport(ports[0]), self.psk, n_values=12)
        self.sent: list[bytes] = []
        send = self.host.transport.send
        self.host.transport.send = lambda data: (self.sent.append(bytes(data)), send(data))[1]
        self.host.connect()
        ctl = IcpgController(spec.user.body, config.sensor_config(), config.icpg, floating=True)
        q, v = ctl.reset()
        self.q, self.omega = np.asarray(q, float), ctl.cpg.state.omega
        self.host.begin_episode(q, v, self.omega, 0)
        self.host.drive([self.omega] * 20, None, 0.0)
        self.host.arm()
        self.commanded: set[tuple] = set()
        self.k = 0
        self.attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def period(self) -> bool:
        """The host commands one period (a target unique to it); whether a fresh sample came back."""
        self.k += 1
        target = self.q + 1e-7 * (self.k % 1000)
        self.commanded.add(tuple(target.tolist()))
        if self.k % 20 == 0:
            self.host.drive([self.omega] * 20, None, 0.0)
        before = self.host.samples_received
        self.host.exchange(target[None])
        return self.host.samples_received == before + 1


_RIG: list = []


def _packet_case(case) -> str:
    from exo_hri_bench.device import wire
    from exo_hri_bench.device.supervisor import State

    if not _RIG:
        _RIG.append(_PacketRig())
    rig = _RIG[0]
    rig.period()  # fresh material to mutate
    for op, a, b in case:
        if op == "random":
            data = os.urandom(a % 400)
        elif op == "flip":
            data = bytearray(rig.sent[-1 - a % min(len(rig.sent), 50)])
            for j in (a, b, a * 7 + b):
                data[j % len(data)] ^= 1 + (b % 255)
            data = bytes(data)
        elif op == "replay":
            data = rig.sent[-1 - a % min(len(rig.sent), 200)]
        elif op == "truncate":
            src = rig.sent[-1 - a % min(len(rig.sent), 50)]
            data = src[: b % len(src)]
        else:  # "forge": a well-formed packet of a type under a key that is not the session's
            kind = (a % 8) + 1
            body = _zero_body(wire, kind)
            if kind == wire.COMMAND:  # fresh, in range: only its tag can keep it out
                body = (rig.host._answerable, wire.MODE_POSITION, *(rig.q + 0.01).tolist())
            data = wire.encode(kind, rig.endpoint.session, 2**63 + b, 0.0, body, bytes(32))
        rig.attacker.sendto(data, rig.address)
    try:
        fresh = rig.period()
    except Exception:  # noqa: BLE001  (the host could not run a period)
        fresh = False
    if rig.server_error or not rig.thread.is_alive() or not fresh or rig.endpoint.supervisor.state is not State.ACTIVE:
        _RIG.clear()  # the next case starts a fresh rig
        return "session_lost"
    foreign = [c for c in rig.applied if c is not None and tuple(c.targets) not in rig.commanded]
    rig.applied.clear()
    return "unauthenticated" if foreign else "ok"


def _zero_body(wire, kind: int) -> tuple:
    n = {wire.HELLO: 1, wire.WELCOME: 2}.get(kind)
    if n is not None:
        return (b"\0" * 16,) * n
    if kind == wire.WORLD:
        return (1, 1.8, 0.0, *[1.8] * wire.WORLD_PERIODS)
    if kind == wire.STATUS:
        return (0.0, 0, 0, 0, 0, 0, *[0.0] * 12)
    return tuple(0 if "Q" in c or "B" in c or "I" in c else 0.0 for c in _body_codes(wire, kind))


def _body_codes(wire, kind: int) -> list[str]:
    import re

    fmt = wire._BODIES[kind].format.lstrip("<")
    out = []
    for count, code in re.findall(r"(\d*)([a-zA-Z])", fmt):
        if code == "x":
            continue
        out += [code] * int(count or 1)
    return out


def _self_check_crash(case) -> str:
    os.abort()  # SIGABRT: stands in for a crash in C, to check that the runner counts one


def _self_check_hang(case) -> str:
    time.sleep(3600.0)  # stands in for an endless loop
    return "ok"


#: The CLI's ``parse_command``, handed in by whoever fuzzes the CLI (the CLI itself): this harness sits
#: below the CLI in the package's layers and does not import it.
_CLI_PARSER = None


def set_cli_parser(parse) -> None:
    """Give the ``cli`` surface the CLI's ``parse_command`` (in this process)."""
    global _CLI_PARSER
    _CLI_PARSER = parse


_RUNNERS = {"action": _action_case, "task_file": _task_file_case, "config": _config_case, "cli": _cli_case,
            "command": _command_case, "packet": _packet_case, "_crash": _self_check_crash, "_hang": _self_check_hang}


# ------------------------------------------------------------------------- isolated execution
#: What the surfaces' cases import, loaded before the worker says it is ready.
_WARM_MODULES = ("exo_hri_bench.envs.paper", "exo_hri_bench.specs.scenarios", "exo_hri_bench.specs.taskspec",
                 "exo_hri_bench.suite.indego", "exo_hri_bench.model.physics", "exo_hri_bench.user.profile")


def _worker(conn, cli_parser=None) -> None:
    import importlib
    import resource

    set_cli_parser(cli_parser)
    for name in _WARM_MODULES:
        importlib.import_module(name)

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP_BYTES, MEMORY_CAP_BYTES))
    devnull = os.open(os.devnull, os.O_WRONLY)  # what the commands under test print is not the report
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    conn.send("ready")  # imports done: a case's time limit counts from here, not from the process start
    while True:
        job = conn.recv()
        if job is None:
            return
        conn.send(classify(*job))


class IsolatedRunner:
    """Runs cases one at a time in a child process; a case past ``timeout_s`` is a hang (the child is
    killed and replaced), a child that dies is a crash. A case's time counts from the moment its
    worker is ready (its imports done, up to ``start_timeout_s``), so a slow start on a loaded
    machine is never mistaken for a hang."""

    def __init__(self, timeout_s: float = 60.0, cli_parser=None, start_timeout_s: float = 300.0) -> None:
        self.timeout_s, self._cli_parser, self.start_timeout_s = timeout_s, cli_parser, start_timeout_s
        self._ctx = multiprocessing.get_context("spawn")
        self._start()

    def _start(self) -> None:
        self._conn, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=_worker, args=(child, self._cli_parser), daemon=True)
        self._proc.start()
        self._ready = False

    def _wait_ready(self) -> bool:
        """Whether the worker said it is ready within ``start_timeout_s`` (once per worker)."""
        if not self._ready:
            try:
                self._ready = self._conn.poll(self.start_timeout_s) and self._conn.recv() == "ready"
            except (EOFError, OSError):
                self._ready = False
        return self._ready

    def run(self, surface: str, case: Any) -> str:
        return self.run_detailed(surface, case)[0]

    def run_detailed(self, surface: str, case: Any) -> tuple[str, str]:
        """The outcome, and what went wrong for an uncaught exception."""
        if not self._wait_ready():
            code = self._proc.exitcode
            self.restart()
            return "crash", f"the worker did not start within {self.start_timeout_s:g} s (exit code {code})"
        try:
            self._conn.send((surface, case))
        except (BrokenPipeError, OSError):
            self.restart()
            return "crash", "the worker could not be reached"
        if self._conn.poll(self.timeout_s):
            try:
                return self._conn.recv()
            except EOFError:
                code = self._proc.exitcode
                self.restart()
                return "crash", f"the worker died (exit code {code})"
        self.restart()
        return "hang", f"no answer within {self.timeout_s:g} s"

    def restart(self) -> None:
        """A fresh worker (each surface starts with one, so no surface inherits another's memory)."""
        self._proc.kill()
        self._proc.join()
        self._start()

    def close(self) -> None:
        try:
            self._conn.send(None)
        except OSError:
            pass
        self._proc.join(5)
        if self._proc.is_alive():
            self._proc.kill()


def _draw_cases(strategy, n: int, seed: int, run) -> None:
    """Feed ``n`` examples of ``strategy`` (hypothesis, seeded, generation only: no shrinking) to ``run``."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hseed

    @hseed(seed)
    @settings(max_examples=n, database=None, deadline=None, phases=["generate"],
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def each(case):
        run(case)

    each()


def fuzz(cases: int = 10_000, seed: int = 0, timeout_s: float = 60.0, surfaces: tuple[str, ...] = SURFACES,
         progress: bool = False, cli_parser=None) -> dict[str, Any]:
    """Draw ``cases`` cases spread over ``surfaces`` (hypothesis, seeded) and run each isolated; returns
    the counts per surface and outcome, and up to 5 examples of each bad outcome. The ``cli`` surface
    needs ``cli_parser``, the CLI's ``parse_command``."""
    if "cli" in surfaces and cli_parser is None:
        raise ValueError("fuzzing the cli surface needs cli_parser=exo_hri_bench.cli.parse_command")
    strats = strategies()
    counts = {s: Counter() for s in surfaces}
    examples: dict[str, list] = {}
    runner = IsolatedRunner(timeout_s, cli_parser)
    t0 = time.perf_counter()

    def record(surface: str, case: Any) -> None:
        outcome, detail = runner.run_detailed(surface, case)
        counts[surface][outcome] += 1
        if outcome in BAD and len(examples.setdefault(outcome, [])) < 5:
            examples[outcome].append({"surface": surface, "case": repr(case)[:300], "detail": detail})

    per = [cases // len(surfaces) + (i < cases % len(surfaces)) for i in range(len(surfaces))]
    try:
        for i, (surface, n) in enumerate(zip(surfaces, per, strict=True)):
            if i:
                runner.restart()
            _draw_cases(strats[surface], n, seed, lambda case, surface=surface: record(surface, case))
            if progress:
                print(f"{surface}: {dict(counts[surface])}", flush=True)
    finally:
        runner.close()
    totals = Counter()
    for c in counts.values():
        totals.update(c)
    return {"cases": sum(totals.values()), "seed": seed, "wall_s": time.perf_counter() - t0,
            "totals": {o: totals.get(o, 0) for o in OUTCOMES},
            "per_surface": {s: {o: counts[s].get(o, 0) for o in OUTCOMES} for s in surfaces},
            "examples": examples}
