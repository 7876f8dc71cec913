"""The compiled plant loop (csrc/plant.c) and the period's compiled scoring (csrc/score.c) against
their Python statement, the oracle of tests/oracle/plant.py: whole episodes, bit for bit (the
tolerance is 0: the oracle performs C's operations in C's order)."""

import contextlib

import numpy as np
import pytest
from oracle.plant import PythonPlant, PythonScore, python_plant

from exo_hri_bench import native
from exo_hri_bench.control.episode import Episode, LoopConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.specs.taskspec import load_task


def test_the_compiled_plant_is_built():
    """The install builds it (setup.py)."""
    assert native.available(), native.WHY_NOT


def _episode(task, plant, max_rounds=None, schedule=(2.3, 1.0), segment_s=1.5, sensor_rate_hz=200.0):
    spec = load_task(task)
    profile = spec.user if spec.user is not None else spec.heldout_users[0]
    with python_plant() if plant == "python" else contextlib.nullcontext():
        loop = Episode(make_physics(SceneConfig(user=profile.body)), profile,
                          LoopConfig(warmup_s=0.5, sensor_rate_hz=sensor_rate_hz), spec.reward_config())
    oracle = isinstance(loop.device.plant, PythonPlant) and isinstance(loop._score, PythonScore)
    assert oracle == (plant == "python")
    if max_rounds is not None:
        loop.device.user.solver.max_rounds = max_rounds
    loop.reset(schedule, segment_s, np.random.default_rng(7))
    k = 0
    while not loop.done:  # an agent that amplifies, then reverses: assists, resists and relaxes all occur
        loop.run_agent_period(loop.energy_used * (2.0 if k % 5 else -3.0))
        k += 1
    return loop


@pytest.mark.slow
@pytest.mark.parametrize("task", ["weak_muscle", "strong_muscle", "fatigue"])
def test_compiled_and_python_plants_give_identical_episodes(task):
    ref, fast = _episode(task, "python"), _episode(task, "compiled")
    a, b = ref.record(), fast.record()
    assert set(np.unique(a["user_pushing"])) == {-1.0, 0.0, 1.0}  # every branch of the user ran
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert ref.user_pushing == fast.user_pushing and fast.device.plant.fallbacks == 0
    assert not np.array_equal(a["energy"], fast.record()["energy_true"])  # (the channels are not all alike)
    # what the scoring carries between periods, and what the agent sees
    for name in ("_e_est_raw", "_e_true_raw", "_p_true_last", "energy", "energy_true", "jump"):
        assert getattr(ref, name) == getattr(fast, name), name
    np.testing.assert_array_equal(ref.tau_est, fast.tau_est)
    if task == "fatigue":  # C integrated MuscleFatigue's own state, the oracle too
        np.testing.assert_array_equal(ref.device.user.fatigue.active, fast.device.user.fatigue.active)
        assert fast.device.user.fatigue.capacity.min() < 1.0


def test_two_physics_steps_per_sensor_sample_agree_too():
    """At 100 Hz sensors the loop takes two 5 ms physics steps per sample (the user acts at each)."""
    ref, fast = (_episode("strong_muscle", plant, sensor_rate_hz=100.0) for plant in ("python", "compiled"))
    assert fast.device.steps_per_sample == 2
    for name, values in ref.record().items():
        np.testing.assert_array_equal(values, fast.record()[name], err_msg=name)


def test_the_scipy_fallback_runs_from_c_and_agrees():
    """With one active-set round allowed, solves end in scipy's bvls, called back from C."""
    ref, fast = _episode("strong_muscle", "python", max_rounds=1), _episode("strong_muscle", "compiled", max_rounds=1)
    assert fast.device.plant.fallbacks > 0
    for name, values in ref.record().items():
        np.testing.assert_array_equal(values, fast.record()[name], err_msg=name)


def test_the_oracle_comparison_can_fail():
    """A one-ulp change to the oracle user's torque shape is seen in the episode record."""
    import math

    ref = _episode("strong_muscle", "compiled")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("oracle.plant.math.tanh", lambda x, tanh=math.tanh: tanh(x) * (1.0 + 2.0**-52))
        off = _episode("strong_muscle", "python")
    assert any(not np.array_equal(v, off.record()[k]) for k, v in ref.record().items())


def test_a_rebuilt_physics_is_refused_not_written_into():
    """The C loop holds MjData's addresses; after a rebuild they are freed, so running must raise."""
    spec = load_task("weak_muscle")
    physics = make_physics(SceneConfig(user=spec.user.body))
    loop = Episode(physics, spec.user, LoopConfig(warmup_s=0.1), spec.reward_config())
    loop.reset((1.6,), 0.5, np.random.default_rng(0))
    physics.rebuild(SceneConfig(user=spec.user.body))
    with pytest.raises(RuntimeError, match="rebuilt"):
        loop.run_agent_period(0.0)


@pytest.mark.parametrize("name", ["plant", "score", "estimator", "icpg"])
def test_each_struct_is_built_from_the_table_c_states(name):
    """The ctypes type of each compiled struct comes from C's own field table (csrc/reflect.h): every
    field at the offset and of the size the compiler gave it, and the same total size."""
    import ctypes

    cls = native.structure(name)
    assert ctypes.sizeof(cls) == native.LIB.exo_struct_size(name.encode()) > 0
    assert len(cls._fields_) > 5


def test_a_table_that_misstates_a_field_is_refused():
    """A row whose size or kind disagrees with the compiler's layout (here a double stated as an int,
    which moves every later field) is caught when the type is built, before any C call."""
    rows = [("a", 0, 8, 0, "d"), ("b", 8, 4, 0, "i"), ("c", 16, 8, 0, "d")]
    assert native.build_structure("ok", rows, 24)  # the layout a C compiler gives {double; int; double}
    with pytest.raises(RuntimeError, match="does not lay out"):
        native.build_structure("bad", [("a", 0, 8, 0, "i"), *rows[1:]], 24)
