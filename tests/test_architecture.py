"""The package's layers (docs/architecture.md): every module imports only from its own layer or the
ones below, and no modules import each other in a cycle, function-local imports included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "exo_hri_bench"
#: Lowest first. A top-level module or a subpackage belongs to exactly one layer.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("validation", "io", "stats", "native", "joints", "plots", "cli_types"),  # foundation, shared by all
    ("icpg",),  # the method's equations
    ("model",),  # the MuJoCo scene
    ("user",),  # the simulated user
    ("estimation",),  # what a device can know
    ("device",),  # the controller–plant boundary: protocol, wire, supervisor, network, faults, recording
    ("simulator",),  # the simulated device behind it: MuJoCo, the compiled plant and scoring, the emulator
    ("control",),  # the controller and its loop
    ("specs", "provenance"),  # task definitions; what a result records of where it came from
    ("hardware",),  # a real actuator SDK (opensourceleg): the bridge, simulated actuators
    ("suite",),  # dm_control domain
    ("envs",),  # Gymnasium ids
    ("leaderboard",),
    ("personalize",),  # the personalization track: a few trials with each held-out wearer
    ("perf",),  # probes and diagnostics
    ("deploy",),  # toward a device: the pre-hardware validation, host sessions, key files
    ("cli", "reproduce", "learning_curve", "rollout"),  # the applications
)
LAYER_OF = {unit: i for i, units in enumerate(LAYERS) for unit in units}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every exo_hri_bench module ``path`` imports (``from exo_hri_bench.x import y`` counts y when y
    is a module)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "exo_hri_bench":
            out.add(node.module)
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists() or \
                        (PACKAGE.parent / sub.replace(".", "/") / "__init__.py").exists():
                    out.add(sub)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "exo_hri_bench")
    return out


def _unit(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None  # None: the package root


GRAPH = {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}


def test_every_module_has_a_layer():
    units = {_unit(m) for m in GRAPH} - {None}
    assert units <= set(LAYER_OF), f"modules outside every layer: {sorted(units - set(LAYER_OF))}"


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _unit(m) is not None))
def test_imports_point_down(module):
    here = LAYER_OF[_unit(module)]
    upward = sorted(dep for dep in GRAPH[module] if _unit(dep) is not None and LAYER_OF[_unit(dep)] > here)
    assert not upward, f"{module} (layer {here}) imports from above: {upward}"


def test_no_import_cycles():
    """Depth-first search over module → imported module (the package root, which only registers the
    Gymnasium ids, is left out)."""
    graph = {m: {d for d in deps if d in GRAPH and _unit(d) is not None and d != m}
             for m, deps in GRAPH.items() if _unit(m) is not None}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                raise AssertionError(f"import cycle: {' -> '.join(stack[stack.index(d):] + [d])}")
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_the_layer_check_catches_an_upward_import(tmp_path):
    """The check is not vacuous: an import of the controller from the model would be flagged."""
    bad = tmp_path / "bad.py"
    bad.write_text("from exo_hri_bench.control.episode import Episode\n")
    deps = _imports(bad)
    assert "exo_hri_bench.control.episode" in deps
    assert LAYER_OF[_unit("exo_hri_bench.control.episode")] > LAYER_OF["model"]


@pytest.mark.slow
def test_an_episode_loads_no_network_code():
    """Making and stepping a physics env imports nothing of the device link: no wire, supervisor,
    network host, emulator or in-process link on the simulation's path."""
    import subprocess
    import sys

    code = ("import sys, gymnasium as gym, numpy as np, exo_hri_bench\n"
            "env = gym.make('ExoHRI/Indego-WeakMuscle-v4'); env.reset(seed=0); env.step(np.zeros(1, np.float32))\n"
            "print(' '.join(m for m in sys.modules if m.startswith('exo_hri_bench')))")
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                timeout=300).stdout.split())
    assert "exo_hri_bench.simulator.device" in loaded  # (the probe sees the env's modules)
    network = {"exo_hri_bench.device.wire", "exo_hri_bench.device.supervisor", "exo_hri_bench.device.network",
               "exo_hri_bench.device.faults", "exo_hri_bench.device.recording", "exo_hri_bench.simulator.endpoint",
               "exo_hri_bench.simulator.link"}
    assert not loaded & network, f"an episode loaded network code: {sorted(loaded & network)}"


def test_a_step_crosses_three_objects_between_the_env_and_the_compiled_plant():
    """Traced: the Python frames between ``IndegoEnv.step`` and ``CompiledPlant.run`` belong to three
    objects — the episode, the controller and the simulated device — and no other."""
    import sys

    import numpy as np

    from exo_hri_bench.envs.indego import IndegoEnv
    from exo_hri_bench.simulator.plant import CompiledPlant

    env = IndegoEnv("weak_muscle")
    env.reset(seed=0)
    chains = []

    def profile(frame, event, arg):
        if event == "call" and frame.f_code is CompiledPlant.run.__code__:
            chain, f = [], frame.f_back
            while f is not None and f.f_code is not IndegoEnv.step.__code__:
                chain.append(f.f_locals.get("self"))
                f = f.f_back
            chains.append(chain if f is not None else None)

    sys.setprofile(profile)
    try:
        env.step(np.zeros(1, np.float32))
    finally:
        sys.setprofile(None)
    assert chains and all(c is not None for c in chains), "the plant ran outside the env's step"
    crossed = {id(o): type(o).__name__ for c in chains for o in c if o is not None}
    assert sorted(crossed.values()) == ["Episode", "IcpgController", "SimulatedDevice"], crossed
